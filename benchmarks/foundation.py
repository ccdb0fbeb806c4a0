"""Benchmark: operator build + polar decomposition.

For each case, in a fresh subprocess (so peak memory is its own): load/generate the
mesh, validate it, build every operator the decomposition needs (topology, ``Δ0`` and
its factorisation, face bases, transport, generators, harmonic basis, dual tree),
then decompose a smooth-ish random field and reconstruct it. Reports wall time per
phase and peak resident memory; writes ``benchmarks/results/foundation.md``.

Usage::

    python benchmarks/foundation.py            # beetle (if ../shared exists) + 1M-face sphere
    python benchmarks/foundation.py --quick    # small meshes only

Targets: beetle < 1 s, 1M faces < 30 s and < 4 GB.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "meshes"


def run_case(spec: str) -> dict:
    """Run one case in this process; returns timings (s) and peak RSS (MiB)."""
    import numpy as np

    from polarinterp.field import NRoSyField, decompose, reconstruct
    from polarinterp.mesh import TriMesh
    from polarinterp.mesh.generate import builtin_mesh

    t = {}
    t0 = time.perf_counter()
    if spec.startswith("file:"):
        from polarinterp.io.mesh_io import load_mesh

        V, F = load_mesh(spec[5:])
    else:
        V, F = builtin_mesh(spec)
    t["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    m = TriMesh(V, F, source=spec)
    t["validate"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    _ = m.topology, m.transport, m.angle_defect, m.star1
    t["topology+geometry"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    _ = m.laplacian_factor
    t["factor Δ0"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    _ = m.generators, m.harmonic, m.dual_tree
    t["generators+harmonic+tree"] = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    field = NRoSyField.unit(4, rng.uniform(-np.pi, np.pi, m.n_faces))
    t0 = time.perf_counter()
    p = decompose(m, field)
    t["decompose"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    back = reconstruct(m, p)
    t["reconstruct"] = time.perf_counter() - t0
    err = float(field.angle_error(back).max())
    total = sum(t.values()) - t["load"]
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "case": spec, "V": m.n_vertices, "F": m.n_faces, "genus": m.genus,
        "loops": m.n_boundary_loops, "times": t, "total_excl_load": total,
        "peak_rss_mib": peak, "round_trip_err": err,
    }  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "foundation.md"))
    args = ap.parse_args()
    if args.case:
        print(json.dumps(run_case(args.case)))
        return 0
    cases = ["icosphere:4", "torus"]
    if (SHARED / "beetle.off").exists():
        cases.insert(0, f"file:{SHARED / 'beetle.off'}")
    if not args.quick:
        cases += ["icosphere:8", "torus:1024"]  # 1.31M and 1.05M faces
        if (SHARED / "hole3.off").exists():
            cases.append(f"file:{SHARED / 'hole3.off'}")
    rows = []
    for c in cases:
        proc = subprocess.run(
            [sys.executable, __file__, "--case", c], capture_output=True, text=True, check=True
        )
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(
            f"{c}: |F|={r['F']} total={r['total_excl_load']:.2f}s peak={r['peak_rss_mib']:.0f} MiB "
            f"err={r['round_trip_err']:.1e}",
            flush=True,
        )
    phases = list(rows[0]["times"])
    lines = [
        "# Foundation benchmark: operator build + polar decomposition",
        "",
        f"Machine: {platform.machine()}, {platform.python_version()}, "
        f"{__import__('os').cpu_count()} cores. Command: `python benchmarks/foundation.py`.",
        "Each case runs in its own process; 'total' excludes file loading; peak = max RSS.",
        "",
        "| case | V | F | g | loops | "
        + " | ".join(phases)
        + " | total (s) | peak RSS (MiB) | round trip err |",
        "|" + "---|" * (len(phases) + 8),
    ]
    for r in rows:
        name = Path(r["case"][5:]).name if r["case"].startswith("file:") else r["case"]
        lines.append(
            f"| {name} | {r['V']} | {r['F']} | {r['genus']} | {r['loops']} | "
            + " | ".join(f"{r['times'][p]:.3f}" for p in phases)
            + f" | {r['total_excl_load']:.2f} | {r['peak_rss_mib']:.0f}"
            + f" | {r['round_trip_err']:.1e} |"
        )
    lines += ["", "Targets: beetle < 1 s; 1M faces < 30 s and < 4 GB (4096 MiB)."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
