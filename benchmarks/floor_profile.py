"""Where a fast run's time beyond the floor goes, per Fig. 16 mesh.

For each mesh named on the command line: one warm-up run of ``configs/fast.yaml``
(n = 50, the benchmark's keyframes from ``benchmarks/cache/fig16``, no baseline), then
``--rounds`` rounds of :func:`floor.floor_seconds` followed by a run on a freshly built
mesh, in this process, as ``benchmarks/fig16.py``'s floor rounds do. Prints the round
with the lowest run ÷ floor: the floor's parts, the run's factorisations
(``memory.factors``), every stage and runner step (``Result.stage_times`` and
``Result.step_times``) and what no entry holds. The table "What keeps the fast choices
above 2× the floor" of ``results/fig16-notes.md`` was read off it.

    python benchmarks/floor_profile.py igea lion chinese_lion beetle sphere

Run ``benchmarks/fig16.py --keyframes-only`` first if the keyframes are missing.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one BLAS thread, as the runs it explains
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cases import CaseSpec, shared_cases
from fig16 import floor_run_config
from floor import floor_seconds


def profile(spec: CaseSpec, n: int, rounds: int) -> list[str]:
    """The report lines of one mesh (see the module docstring)."""
    from polarinterp.run import run_config

    name = spec.name
    rc = floor_run_config(spec, n)
    warm = run_config(rc)
    best = None
    for _ in range(rounds):
        floor = floor_seconds(warm.mesh.V, warm.mesh.F, n, repeats=1)
        res = run_config(rc)
        run = res.wall_time - sum(res.setup_times.values())
        if best is None or run / floor["total"] < best[0] / best[1]["total"]:
            best = (run, floor, res)
    assert best is not None
    run, floor, res = best
    factors = res.memory.get("factors", {}).get("factors", [])
    items = {f"stage.{k}": v["seconds"] for k, v in res.stage_times.items()}
    items.update({f"step.{k}": v for k, v in res.step_times.items()})
    parts = ", ".join(f"{k} {v:.3f}" for k, v in floor.items() if k != "total")
    return [
        f"== {name}: run {run:.3f} s, floor {floor['total']:.3f} s, "
        f"ratio {run / floor['total']:.2f}; floor parts {parts}",
        "   factors: " + ", ".join(f"{f['name']} {f['seconds']:.3f}" for f in factors),
        "   items: "
        + ", ".join(
            f"{k} {v:.3f}" for k, v in sorted(items.items(), key=lambda kv: -kv[1]) if v >= 0.003
        ),
        f"   in no entry: {run - sum(items.values()):.3f}",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="+", help="Fig. 16 case names (benchmarks/cases.py)")
    ap.add_argument("--n", type=int, default=50, help="frames (default 50)")
    ap.add_argument("--rounds", type=int, default=3, help="floor + run rounds (default 3)")
    args = ap.parse_args()
    cases = {c.name: c for c in shared_cases()}
    unknown = [m for m in args.meshes if m not in cases]
    if unknown:
        sys.exit(f"floor_profile: unknown or absent mesh {', '.join(unknown)}; "
                 f"choose from {', '.join(cases)}")  # fmt: skip
    for name in args.meshes:
        for line in profile(cases[name], args.n, args.rounds):
            print(line, flush=True)


if __name__ == "__main__":
    main()
