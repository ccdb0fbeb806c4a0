"""Benchmark: prescribed-index design on the shared meshes with random separated indices.

For every mesh of ``../shared/meshes`` (skipped with a message when absent), every
``N`` of ``--N`` and ``--seeds`` seeds: singularities of index ±1/N at random interior
vertices at least ``--hops`` edges apart (``polarinterp.testing.separated_indices``: on
closed meshes the signs satisfy the index theorem; on meshes with boundary the loops
take the rest; vertices that cannot be regular at this N get the index they need), in
two counts per mesh. Each design is legalised (``design_from_indices``) and checked by
principal matching (``field_indices``) against the prescribed indices.

Reports per mesh and N: designs verified / refused (with the refusal messages) /
failed, how many needed a correction, the largest correction (faces, max and RMS angle
change), the largest edge rotation before and after, and the median design time.

Usage::

    python benchmarks/design_sweep.py                    # N = 1, 2, 4; 10 seeds
    python benchmarks/design_sweep.py --meshes torus,lion --seeds 3

Writes ``benchmarks/results/design-sweep.md`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = (
    Path(os.environ["POLARINTERP_SHARED"]) / "meshes"
    if os.environ.get("POLARINTERP_SHARED")
    else ROOT.parent / "shared" / "meshes"
)


def counts_for(mesh, N: int) -> list[int]:
    """Two singularity counts valid for the index theorem (closed) or any (boundary)."""
    from polarinterp.field.realisable import forced_indices

    if mesh.n_boundary_loops:
        return [4, 12]
    t = abs(N * mesh.chi - sum(forced_indices(mesh, N).values()))
    out = []
    for k in (4, 12):
        k = max(k, t)
        out.append(k + (k - t) % 2)
    return out


def one(mesh, N: int, count: int, seed: int, hops: int) -> dict:
    from polarinterp.errors import UnrealisableError
    from polarinterp.field import field_indices
    from polarinterp.field.design import design_from_indices
    from polarinterp.testing import separated_indices

    sing = separated_indices(mesh, N, count, seed=seed, min_hops=hops)
    t = time.perf_counter()
    try:
        res = design_from_indices(mesh, N, sing)
    except UnrealisableError as exc:
        return {"outcome": "refused", "why": str(exc), "s": time.perf_counter() - t}
    el = time.perf_counter() - t
    _, got = field_indices(mesh, res.field)
    ok = {s["vertex"]: s["index"] for s in got.singularities()} == {
        v: i for v, i in sing.items() if i
    } and np.array_equal(got.boundary, res.indices.boundary) and np.array_equal(
        got.generator, res.indices.generator
    )
    c = res.correction
    return {"outcome": "verified" if ok else "mismatch", "s": el, **c.to_dict()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=None, help="comma-separated mesh stems")
    ap.add_argument("--N", default="1,2,4")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--hops", type=int, default=4)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/design-sweep.md"))
    args = ap.parse_args()
    if not SHARED.is_dir():
        print(f"design_sweep: {SHARED} is absent; nothing to do")
        return 0
    from polarinterp.mesh import TriMesh

    files = sorted(p for p in SHARED.iterdir() if p.suffix in {".obj", ".off"})
    if args.meshes:
        want = set(args.meshes.split(","))
        files = [p for p in files if p.stem in want]
    Ns = [int(x) for x in args.N.split(",")]
    git = ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"]
    rev = subprocess.run(git, capture_output=True, text=True, check=False).stdout.strip() or "?"
    lines = [
        "# Prescribed-index design on the shared meshes (random separated indices)",
        "",
        f"Command: `python benchmarks/design_sweep.py --seeds {args.seeds} --hops {args.hops}"
        f" --N {args.N}`. Singularities ±1/N at random interior vertices ≥ {args.hops} "
        "edges apart; two counts per mesh and N; every design legalised and checked by "
        f"principal matching (at commit `{rev}`). Angles in radians, rotations in units of "
        "π/N; 'corrected': designs that needed a correction (the plain design would show "
        "other indices); 'max faces', 'max angle', 'max RMS': the largest correction.",
        "",
        "| mesh | V | N | counts | verified | refused | mismatch | corrected | max faces "
        "| max angle | max RMS | rotation before (max) | after (max) | median s |",
        "|" + "---|" * 14,
    ]
    refusals: list[str] = []
    bad = 0
    for path in files:
        mesh = TriMesh.load(path)
        for N in Ns:
            rows = []
            cnts = counts_for(mesh, N)
            for count in cnts:
                for seed in range(args.seeds):
                    try:
                        r = one(mesh, N, count, seed, args.hops)
                    except ValueError as exc:  # too few separated vertices
                        r = {"outcome": "skipped", "why": str(exc), "s": 0.0}
                    rows.append(r)
                    if r["outcome"] == "refused":
                        refusals.append(f"- {path.stem}, N={N}, {count} sings, seed {seed}: "
                                        f"{r['why']}")  # fmt: skip
            done = [r for r in rows if r["outcome"] in ("verified", "mismatch")]
            n_ok = sum(r["outcome"] == "verified" for r in rows)
            n_ref = sum(r["outcome"] == "refused" for r in rows)
            n_mis = sum(r["outcome"] == "mismatch" for r in rows)
            bad += n_mis
            corr = [r for r in done if r["applied"]]

            def mx(key: str, rs: list[dict] = corr) -> float:
                return max((r[key] for r in rs), default=0.0)

            lines.append(
                f"| {path.stem} | {mesh.n_vertices} | {N} | {'/'.join(map(str, cnts))} | "
                f"{n_ok} | {n_ref} | {n_mis} | {len(corr)} | {int(mx('faces'))} | "
                f"{mx('max_angle'):.3f} | {mx('rms_angle'):.1e} | "
                f"{mx('max_rotation_before', done):.3f} | {mx('max_rotation_after', done):.3f} | "
                f"{statistics.median(r['s'] for r in rows):.3f} |"
            )
            print(lines[-1], flush=True)
    lines += ["", "Refusals:", ""] + (refusals or ["- none"])
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
