"""Benchmark the Poisson backends on cotan Laplacians of ~25k and ~1M vertices.

Not a test. For each size and backend, in a fresh subprocess (so peak memory is
that backend's alone), it measures

* setup: ``backend.prepare(L, pin=0)`` (factorisation / AMG hierarchy),
* the time of one solve with 1 right-hand side and with 50 right-hand sides,
* the peak resident memory added by setup + one solve, and by setup + all solves
  (the kernel's RSS high-water mark ``VmHWM``, reset just before setup, minus the
  RSS then; covers C/C++ allocations, which tracemalloc would miss; the second
  includes the ``n x k`` right-hand-side and solution copies),
* the worst relative residual (iterative backends: ``tol = 1e-8``).

Times are the minimum over ``--repeat`` repetitions in the same process.

The mesh is a generated torus (a closed surface, jittered so cotan weights vary)
with about the requested number of vertices, or ``--mesh FILE`` subdivided with
``igl.upsample`` until it is at least that large.

Usage::

    python benchmarks/poisson_backends.py --sizes 25000 1000000 [--backends ...]
        [--rhs 50] [--timeout 900] [--mesh ../shared/meshes/lion.off] [--json out.json]

Backends are catalog names, optionally with options: ``scipy-direct`` or
``scipy-direct:permc_spec=COLAMD,diag_pivot_thresh=1.0,symmetric_mode=false``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

DEFAULT_BACKENDS = [
    "scipy-direct",
    "scipy-direct:permc_spec=COLAMD,diag_pivot_thresh=1.0,symmetric_mode=false",
    "cholespy",
    "amg-sa",
    "amg-rs",
    "amg-sa:accel=none",
    "cg-amg",
    "cg",
]


def torus(n_target: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A jittered torus triangulation with about ``n_target`` vertices."""
    nv = max(8, round(np.sqrt(n_target / 3.0)))
    nu = max(8, round(n_target / nv))
    rng = np.random.default_rng(seed)
    u = (np.arange(nu)[:, None] + rng.uniform(-0.2, 0.2, (nu, nv))) * 2 * np.pi / nu
    v = (np.arange(nv)[None, :] + rng.uniform(-0.2, 0.2, (nu, nv))) * 2 * np.pi / nv
    R, r = 3.0, 1.0
    X = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)])
    V = X.reshape(3, -1).T
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = (i * nv + j).ravel()
    b = (((i + 1) % nu) * nv + j).ravel()
    c = (((i + 1) % nu) * nv + (j + 1) % nv).ravel()
    d = (i * nv + (j + 1) % nv).ravel()
    F = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return V, F


def build_laplacian(size: int, mesh: str | None) -> sp.csr_matrix:
    import igl

    if mesh:
        V, F = igl.read_triangle_mesh(mesh)
        while V.shape[0] < size:
            V, F = igl.upsample(V, F)
    else:
        V, F = torus(size)
    return sp.csr_matrix(-igl.cotmatrix(V, F))


def parse_spec(spec: str) -> tuple[str, dict]:
    name, _, rest = spec.partition(":")
    opts: dict = {}
    for item in filter(None, rest.split(",")):
        k, _, v = item.partition("=")
        if v.lower() in {"true", "false"}:
            opts[k] = v.lower() == "true"
        else:
            try:
                opts[k] = int(v) if v.isdigit() else float(v)
            except ValueError:
                opts[k] = v
    return name, opts


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def reset_peak() -> bool:
    """Reset the kernel's RSS high-water mark (Linux >= 4.0); False if unsupported."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def peak_bytes() -> int:
    """Peak RSS since the last :func:`reset_peak` (``VmHWM``), else ``ru_maxrss``."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def worker(args: argparse.Namespace) -> None:
    from polarinterp.backends import get_backend

    L = build_laplacian(args.size, args.mesh)
    n = L.shape[0]
    rng = np.random.default_rng(0)
    B = rng.standard_normal((n, args.rhs))
    B -= B.mean(axis=0)
    name, opts = parse_spec(args.backend)
    cls = get_backend("poisson", name)
    if not cls.available():
        print(json.dumps({"backend": args.backend, "error": cls.unavailable_message()}))
        return
    solver = cls(opts)
    # warm-up on a tiny system: lazy imports of the solver modules must not count
    # as memory or setup time
    small = build_laplacian(200, None)
    solver.prepare(small, pin=0).solve(np.ones((small.shape[0], 2)) - 1.0 / small.shape[0])
    k_many = args.rhs
    if "iterative" in cls.capabilities and args.iterative_rhs and args.iterative_rhs < args.rhs:
        k_many = args.iterative_rhs  # columns are independent: time scales linearly
    Bm = B[:, :k_many]
    times: dict[str, list[float]] = {"setup": [], "one": [], "many": []}
    peak = peak_setup = base = 0
    res = 0.0
    for rep in range(args.repeat):
        prep = None
        if rep == 0:
            reset_peak()
            base = rss_bytes()
        t0 = time.perf_counter()
        prep = solver.prepare(L, pin=0)
        times["setup"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        prep.solve(B[:, 0])
        times["one"].append(time.perf_counter() - t0)
        res = max(res, float(prep.info.residuals.max()))
        if rep == 0:
            peak_setup = peak_bytes()
        t0 = time.perf_counter()
        prep.solve(Bm)
        times["many"].append((time.perf_counter() - t0) * args.rhs / k_many)
        res = max(res, float(prep.info.residuals.max()))
        if rep == 0:
            peak = peak_bytes()
        if time.perf_counter() - t0 > 60:  # slow backend: one repetition is enough
            break
    t_setup, t_one, t_many = (min(times[k]) for k in ("setup", "one", "many"))
    print(
        json.dumps(
            {
                "backend": args.backend,
                "n": n,
                "nnz": int(L.nnz),
                "setup_s": t_setup,
                "solve1_s": t_one,
                f"solve{args.rhs}_s": t_many,
                "peak_mb": max(peak - base, 0) / 2**20,
                "setup_peak_mb": max(peak_setup - base, 0) / 2**20,
                "residual": res,
                "repeats": len(times["setup"]),
                "many_measured_with": k_many,
                "iterations": int(prep.info.iterations.max()),
            }
        )
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[25000])
    p.add_argument("--backends", nargs="+", default=DEFAULT_BACKENDS)
    p.add_argument("--rhs", type=int, default=50)
    p.add_argument(
        "--iterative-rhs",
        type=int,
        default=0,
        help="iterative backends: time only this many columns and scale to --rhs "
        "(marked 'extrapolated' in the table); 0 = all",
    )
    p.add_argument("--repeat", type=int, default=3, help="timing repetitions (min is reported)")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per backend and size")
    p.add_argument("--mesh", default=None, help="mesh file to subdivide instead of a torus")
    p.add_argument("--json", default=None, help="also write all rows to this file")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--size", type=int, help=argparse.SUPPRESS)
    p.add_argument("--backend", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker(args)
        return
    rows = []
    for size in args.sizes:
        print(f"\n## ~{size} vertices ({args.rhs} right-hand sides)\n", flush=True)
        print(
            f"| backend | n | setup s | 1 rhs s | {args.rhs} rhs s | peak MB (setup + 1 rhs) "
            f"| peak MB (all) | residual | iters |"
        )
        print("|---|---|---|---|---|---|---|---|---|", flush=True)
        for spec in args.backends:
            cmd = [
                sys.executable, str(Path(__file__).resolve()), "--worker",
                "--size", str(size), "--backend", spec,
                "--rhs", str(args.rhs), "--repeat", str(args.repeat),
                "--iterative-rhs", str(args.iterative_rhs),
            ]  # fmt: skip
            if args.mesh:
                cmd += ["--mesh", args.mesh]
            try:
                out = subprocess.run(
                    cmd, capture_output=True, text=True, timeout=args.timeout, check=False
                )
            except subprocess.TimeoutExpired:
                print(f"| {spec} | | timeout > {args.timeout:.0f} s | | | | | | |", flush=True)
                rows.append({"backend": spec, "size": size, "error": "timeout"})
                continue
            lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
            if out.returncode != 0 or not lines:
                err = (out.stderr.strip().splitlines() or ["failed"])[-1]
                print(f"| {spec} | | error: {err} | | | | | | |", flush=True)
                rows.append({"backend": spec, "size": size, "error": err})
                continue
            r = json.loads(lines[-1])
            r["size"] = size
            rows.append(r)
            if "error" in r:
                print(f"| {spec} | | {r['error']} | | | | | | |", flush=True)
                continue
            many = f"{r[f'solve{args.rhs}_s']:.3f}"
            if r["many_measured_with"] < args.rhs:
                many += f" (extrapolated from {r['many_measured_with']})"
            print(
                f"| {spec} | {r['n']} | {r['setup_s']:.3f} | {r['solve1_s']:.3f} | "
                f"{many} | {r.get('setup_peak_mb', float('nan')):.0f} | {r['peak_mb']:.0f} | "
                f"{r['residual']:.1e} | "
                f"{r['iterations']} |",
                flush=True,
            )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
