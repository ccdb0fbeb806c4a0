"""Calibrate / check :mod:`polarinterp.run.memory` against measured peak memory.

Each case runs ``polarinterp run`` in a fresh subprocess (``--quiet``, outputs written)
and reads its peak resident set size (``ru_maxrss`` of the child); the import-only RSS of
the same interpreter is subtracted. Prints one row per case: |V|, |F|, 2g, n, N, the
measured peak above the import baseline, the model's estimate and their ratio.

    python benchmarks/memory_model.py            # the default grid (about 2 minutes)
    python benchmarks/memory_model.py --quick    # three cases

The estimate must stay above the measurement (it is a refusal threshold) without being
wildly pessimistic; the results are kept in ``benchmarks/results/memory_model.md``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

CASES = [
    # (mesh spec, frames, N)
    ("icosphere:2", 10, 4),
    ("icosphere:2", 200, 4),
    ("icosphere:2", 1000, 4),
    ("icosphere:3", 10, 4),
    ("icosphere:3", 400, 4),
    ("icosphere:4", 10, 4),
    ("icosphere:4", 100, 4),
    ("icosphere:4", 400, 4),
    ("torus:32", 100, 2),
    ("torus:64", 300, 2),
    ("genus2:6", 50, 2),
    ("genus3:6", 200, 2),
]
QUICK = [("icosphere:2", 10, 4), ("icosphere:3", 400, 4), ("torus:32", 100, 2)]

_CHILD = textwrap.dedent(
    """
    import json, resource, sys
    import numpy, scipy.sparse, polarinterp.cli
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    from polarinterp.cli import main
    rc = main(sys.argv[1:])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"rc": rc, "base_kib": base, "peak_kib": peak}))
    """
)


def _config(mesh: str, frames: int, N: int) -> str:
    design = (
        "  - design: {method: smoothest}\n"
        "  - design: {method: smoothest, constraints: [{face: 0, angle: 0.7}]}\n"
    )
    return f"mesh: {mesh}\nN: {N}\nframes: {frames}\nseed: 0\nkeyframes:\n{design}"


def measure(mesh: str, frames: int, N: int) -> dict:
    """Run one case in a subprocess; returns the measurement and the model's estimate."""
    from polarinterp.mesh import TriMesh
    from polarinterp.run.memory import estimate_run_memory

    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "c.yaml"
        cfg.write_text(_config(mesh, frames, N))
        out = subprocess.run(
            [sys.executable, "-c", _CHILD, "run", str(cfg), "-o", str(Path(tmp) / "out"), "-q"],
            capture_output=True,
            text=True,
            check=False,
        )
    if out.returncode != 0:
        raise SystemExit(f"{mesh} x {frames}: {out.stderr.strip().splitlines()[-1:]}")
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    m = TriMesh.builtin(mesh)
    est = estimate_run_memory(m.n_vertices, m.n_faces, 2 * m.genus, frames, N)
    measured = (rec["peak_kib"] - rec["base_kib"]) * 1024
    return {
        "mesh": mesh,
        "V": m.n_vertices,
        "F": m.n_faces,
        "2g": 2 * m.genus,
        "n": frames,
        "N": N,
        "measured_mib": measured / 2**20,
        "estimate_mib": est.total / 2**20,
        "ratio": est.total / max(measured, 1),
    }


def main() -> None:
    """Run the grid and print a markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    print("| mesh | V | F | 2g | n | N | measured MiB | estimate MiB | estimate/measured |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case in QUICK if args.quick else CASES:
        r = measure(*case)
        print(
            f"| {r['mesh']} | {r['V']} | {r['F']} | {r['2g']} | {r['n']} | {r['N']} | "
            f"{r['measured_mib']:.1f} | {r['estimate_mib']:.1f} | {r['ratio']:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
