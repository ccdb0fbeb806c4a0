"""The performance floor of the method on one mesh: what no implementation can avoid.

For ``n`` frames the method needs, at the least:

* the cotan Laplacian ``Δ0 = d0ᵀ ⋆1 d0`` (assembled from the mesh), one sparse Cholesky
  of it and ``2n`` back-substitutions (the potentials ``ψ_v`` and the exact parts);
* the face (dual) Laplacian ``d1 d1ᵀ``, one sparse Cholesky and ``n`` back-substitutions
  (the detail part).

:func:`floor_seconds` measures exactly that with CHOLMOD (through cholespy) on a fresh
copy of the mesh, multi-right-hand-side solves, in the calling process — benchmarks call
it right before the run it is compared with, so machine load affects both alike. The
ratio ``run / floor`` is the yardstick (target: at most about 2 for the fast choices).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = ["floor_seconds"]


def _cholesky(A: sp.csr_matrix, pin: int | np.ndarray) -> Any:
    """CHOLMOD factor of ``A`` with the unknowns ``pin`` removed (SPD)."""
    from cholespy import CholeskySolverD, MatrixType

    keep = np.ones(A.shape[0], dtype=bool)
    keep[pin] = False
    B = sp.csr_matrix(A[keep][:, keep]).tocoo()
    return CholeskySolverD(B.shape[0], B.row.astype(np.int32), B.col.astype(np.int32),
                           B.data, MatrixType.COO), int(B.shape[0])  # fmt: skip


def floor_seconds(V: np.ndarray, F: np.ndarray, n: int, repeats: int = 3) -> dict[str, float]:
    """Seconds of the floor for mesh ``(V, F)`` and ``n`` frames (median of ``repeats``).

    Parameters
    ----------
    V : ndarray, shape (|V|, 3)
    F : ndarray of int, shape (|F|, 3)
    n : int
        Frames (intervals).
    repeats : int
        Timed repetitions; the median is returned.

    Returns
    -------
    dict
        ``total`` and its parts: ``operators`` (assembling ``Δ0`` and ``d1 d1ᵀ`` from
        scratch), ``factor_vertex``, ``solve_vertex`` (``2n`` columns), ``factor_face``,
        ``solve_face`` (``n`` columns), seconds.
    """
    from polarinterp.mesh import TriMesh

    runs: list[dict[str, float]] = []
    rng = np.random.default_rng(0)
    for _ in range(repeats):
        t0 = time.perf_counter()
        mesh = TriMesh(V, F, validate=False)
        L = sp.csr_matrix(mesh.laplacian)
        D = sp.csr_matrix(mesh.d1_reduced)
        Lf = sp.csr_matrix(D @ D.T)
        t1 = time.perf_counter()
        # the vertex of largest degree, and the ears (no interior edge: zero rows of Δ0)
        diag = L.diagonal()
        pin = np.append(np.flatnonzero(diag == 0), int(np.argmax(diag)))
        fv, mv = _cholesky(L, pin)
        t2 = time.perf_counter()
        X = np.zeros((mv, 2 * n))
        fv.solve(np.ascontiguousarray(rng.standard_normal((mv, 2 * n))), X)
        t3 = time.perf_counter()
        ff, mf = _cholesky(Lf, 0)
        t4 = time.perf_counter()
        Y = np.zeros((mf, n))
        ff.solve(np.ascontiguousarray(rng.standard_normal((mf, n))), Y)
        t5 = time.perf_counter()
        runs.append({
            "operators": t1 - t0, "factor_vertex": t2 - t1, "solve_vertex": t3 - t2,
            "factor_face": t4 - t3, "solve_face": t5 - t4, "total": t5 - t0,
        })  # fmt: skip
    return {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
