"""Benchmark the face graph's orderings: METIS on the face graph vs derived from the
vertex graph's nested dissection (``polarinterp.mesh.orderings.face_ordering``).

Not a test. For one mesh (a generated torus ``--nu`` with ``nv = nu // 2``, or
``--mesh FILE``) it measures

* the time of METIS's nested dissection of the vertex graph and of the face graph, and
  of the derivation of a face ordering from the vertex one,
* for each face ordering (``metis``: METIS on the face graph; ``derived``), on the two
  face-graph matrices a run factorises — the face Laplacian ``d1_r d1_rᵀ`` with face 0
  pinned (eq. 8; closed meshes only) and the smoothest design's ``A + εM`` (complex,
  ``N = 1``) —: ``nnz(L + U)``, the SuperLU factorisation (as ``scipy-metis`` does it:
  the permuted matrix, natural order, ``SymmetricMode``, no pivoting) and one solve
  (the minimum of ``--solves``).

Run it with one BLAS thread and, on a shared machine, under the benchmark lock::

    OPENBLAS_NUM_THREADS=1 flock /tmp/polarinterp-bench.lock \\
        python benchmarks/orderings.py --nu 316

Results: ``benchmarks/results/orderings.md``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu


def _mesh(args: argparse.Namespace):
    from polarinterp.mesh import TriMesh
    from polarinterp.mesh.generate import torus

    if args.mesh:
        return TriMesh.from_file(args.mesh)
    return TriMesh(*torus(nu=args.nu, nv=args.nu // 2), source=f"torus:{args.nu}")


def _factor(A: sp.spmatrix, perm: np.ndarray, solves: int) -> tuple[int, float, float]:
    t0 = time.perf_counter()
    Ap = sp.csc_matrix(sp.csr_matrix(A)[perm][:, perm])
    lu = splu(Ap, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    tf = time.perf_counter() - t0
    nnz = int(lu.L.nnz + lu.U.nnz)
    b = np.random.default_rng(0).standard_normal(A.shape[0]).astype(A.dtype)
    ts = np.inf
    for _ in range(solves):
        t0 = time.perf_counter()
        lu.solve(b)
        ts = min(ts, time.perf_counter() - t0)
    return nnz, tf, ts


def _without(perm: np.ndarray, pin: int) -> np.ndarray:
    p = perm[perm != pin]
    return np.where(p > pin, p - 1, p)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nu", type=int, default=316, help="torus segments (316: 100k faces)")
    ap.add_argument("--mesh", help="a mesh file instead of the torus")
    ap.add_argument("--solves", type=int, default=5)
    args = ap.parse_args()

    from polarinterp.backends.poisson_scipy import nested_dissection

    from polarinterp.field.smoothest import connection_laplacian
    from polarinterp.mesh.orderings import edge_graph, face_ordering

    m = _mesh(args)
    t = m.topology
    print(f"mesh {m.source}: {m.n_vertices} vertices, {m.n_faces} faces", flush=True)
    t0 = time.perf_counter()
    pv = nested_dissection(edge_graph(m.n_vertices, t.edges))
    t_vertex = time.perf_counter() - t0
    t0 = time.perf_counter()
    pf_metis = nested_dissection(edge_graph(m.n_faces, t.edge_faces[t.interior]))
    t_metis = time.perf_counter() - t0
    t0 = time.perf_counter()
    pf_derived = face_ordering(m.F, t.face_edges, t.edge_faces, pv)
    t_derived = time.perf_counter() - t0
    print(f"vertex graph METIS {t_vertex:.3f} s", flush=True)
    A = connection_laplacian(m, 1)
    design = (A + 1e-8 * abs(A.diagonal()).max() * sp.diags(m.face_areas)).tocsc()
    closed = bool(t.interior.all())
    if closed:
        lap = (m.d1_reduced @ m.d1_reduced.T).tocsc()[1:][:, 1:]
    print("| face ordering | seconds | matrix | nnz(L+U) | factor (s) | solve (s) |")
    print("|---|---|---|---|---|---|")
    for name, perm, secs in (("metis", pf_metis, t_metis), ("derived", pf_derived, t_derived)):
        rows = [("design A + εM", design, perm)]
        if closed:
            rows.insert(0, ("face Laplacian", lap, _without(perm, 0)))
        for label, M, p in rows:
            nnz, tf, ts = _factor(M, p, args.solves)
            print(
                f"| {name} | {secs:.3f} | {label} | {nnz / 1e6:.2f} M | {tf:.3f} | {ts:.4f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
