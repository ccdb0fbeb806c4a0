"""Benchmark: the geodesic work of ``configs/fast.yaml`` runs on the Fig. 16 meshes.

Per mesh, one run of the fast choices (``n`` frames, the cached keyframes of
``benchmarks/fig16.py``; not timed) gives the matching's sites and plan. Then, on a
freshly built mesh per repetition (its topology built first, as in a run, where the
preprocessor has built it), the geodesic calls the runner and the splatter make are
timed:

* ``prepare`` — the geodesic backend's preparation (``runner.geodesic_preparation``);
* ``matrix`` — the sites' distance matrix with its distance fields
  (``runner.matching_problem``, less its site bookkeeping);
* ``paths`` — the vertex paths of the plan's transfers (in the splatter's time), with
  the extra fields of paths that start on a boundary loop;

with the counts of distance fields and paths. Minimum of ``--repeats``; BLAS pinned to
one thread. Usage::

    python benchmarks/geodesics.py                      # all shared meshes, heat
    python benchmarks/geodesics.py --meshes igea lion --geodesic heat-native
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from cases import ROOT, shared_cases  # noqa: E402

KEYS = ROOT / "benchmarks" / "cache" / "fig16"


def run_sites(spec, n: int, geodesic: str):  # type: ignore[no-untyped-def]
    """One run of the fast choices: ``(mesh, sources, targets, plan)`` of its matching."""
    from polarinterp.config.models import RunConfig
    from polarinterp.run import run_config

    base = yaml.safe_load((ROOT / "configs" / "fast.yaml").read_text())
    cfg = dict(base, mesh=spec.mesh, N=spec.N, frames=n)
    cfg["keyframes"] = [{"npz": str(KEYS / f"{spec.name}-k{i}.npz")} for i in (0, 1)]
    cfg["output"] = dict(cfg.get("output") or {}, baseline=False)
    cfg["backends"] = dict(cfg["backends"], geodesic=geodesic)
    res = run_config(RunConfig.model_validate(cfg))
    seg = res.segments[0]
    mp = seg.stages["matching_problem"]
    plan = np.asarray(seg.stages["matcher"].plan)
    return res.mesh, mp.sources.as_list(), mp.targets.as_list(), plan


def time_geodesics(V, F, sources, targets, plan, geodesic: str) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Seconds of prepare / matrix / paths and the counts on a fresh mesh."""
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics.geodesics import site_geodesics
    from polarinterp.registry import get_plugin_manager

    mesh = TriMesh(V, F)
    _ = mesh.topology  # built by the preprocessor in a run
    rec = get_plugin_manager().backend("geodesic", geodesic)
    backend = rec.factory(rec.options_model())
    sg = site_geodesics(mesh, backend)
    t0 = time.perf_counter()
    sg.prepare()
    t1 = time.perf_counter()
    D = sg.distance_matrix(sources, targets)
    t2 = time.perf_counter()
    n_matrix = len(sg._fields)
    n_paths = 0
    for i, j in zip(*np.nonzero(plan), strict=True):
        a, b = sources[i], targets[j]
        if a == b and a[0] == "loop":
            continue
        sg.path(a, b)
        n_paths += 1
    t3 = time.perf_counter()
    assert D.shape == plan.shape
    return {"prepare": t1 - t0, "matrix": t2 - t1, "paths": t3 - t2,
            "fields": float(n_matrix), "path_fields": float(len(sg._fields) - n_matrix),
            "n_paths": float(n_paths)}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", nargs="*", default=None)
    ap.add_argument("--geodesic", default="heat")
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    specs = [s for s in shared_cases() if args.meshes is None or s.name in args.meshes]
    if not specs:
        print("no shared meshes found", file=sys.stderr)
        return 1
    print(f"| mesh | nV | sites | fields (+paths') | paths | prepare | matrix | paths s | "
          f"prepare+matrix | all |  # {args.geodesic}, min of {args.repeats}, load "
          f"{os.getloadavg()[0]:.2f}")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec in specs:
        mesh, src, tgt, plan = run_sites(spec, args.n, args.geodesic)
        rows = [time_geodesics(mesh.V, mesh.F, src, tgt, plan, args.geodesic)
                for _ in range(args.repeats)]  # fmt: skip
        best = {k: min(r[k] for r in rows) for k in rows[0]}
        print(f"| {spec.name} | {mesh.n_vertices} | {len(src)}×{len(tgt)} | "
              f"{int(best['fields'])} (+{int(best['path_fields'])}) | {int(best['n_paths'])} | "
              f"{best['prepare']:.4f} | {best['matrix']:.4f} | {best['paths']:.4f} | "
              f"{best['prepare'] + best['matrix']:.4f} | "
              f"{best['prepare'] + best['matrix'] + best['paths']:.4f} |", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
