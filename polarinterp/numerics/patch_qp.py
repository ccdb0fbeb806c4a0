r"""The legalisation's patch QP as Clarabel takes it, assembled from index arrays.

:func:`polarinterp.numerics.legalize.legal_correction` solves, per frame and patch
(faces ``P``, the interior edges ``C`` touching them),

.. math::

    \min_β \tfrac12 \sum_{f∈P} w_f β_f^2 \quad\text{s.t.}\quad
    G_C D β = 0,\quad -b_C - θ_C \le D β \le b_C - θ_C,\qquad D = d_1^⊤[C, P].

:func:`grow` and :func:`circulation` grow a patch and sum holonomies on it (the cost of
the patch, not of the mesh); :func:`patch_system` builds Clarabel's ``(A, b)`` for it in
one sparse construction (``[G_C D; D; −D]``, the equalities first); scipy's row and
column slicing and stacking, used before, made ~17 sparse matrices per QP and cost more
than the solve itself on small meshes (45 QPs of a 1.7k-face mesh: 0.13 s of assembly,
0.03 s of Clarabel).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = [
    "circulation", "grow", "members", "patch_equalities", "patch_matrix", "patch_rows",
    "patch_system", "rows_coo",
]


def members(values: np.ndarray, size: int) -> np.ndarray:
    """``np.unique(values)`` for indices in ``[0, size)``, sorted int64 (the same array).

    By a mask of ``size`` entries when ``values`` is not much shorter than that (a
    patch's faces or edges: no sort of the repeated indices), else by ``np.unique``.
    """
    v = np.asarray(values).reshape(-1)
    if v.size * 16 < size:
        return np.unique(v).astype(np.int64, copy=False)
    mask = np.zeros(size, dtype=bool)
    mask[v] = True
    return np.flatnonzero(mask).astype(np.int64, copy=False)


def rows_coo(M: sp.csr_matrix, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows ``rows`` of CSR ``M`` as COO ``(local row, column, value)`` (no scipy slicing).

    Parameters
    ----------
    M : csr_matrix, shape (m, k)
    rows : (r,) int
        Row numbers (any order, repeats allowed).

    Returns
    -------
    local, column : (nnz,) int64
        Position of the row in ``rows``, column in ``M``; in ``M[rows]``'s order.
    value : (nnz,) float
    """
    start = M.indptr[rows]
    cnt = M.indptr[rows + 1] - start
    total = int(cnt.sum())
    local = np.repeat(np.arange(rows.size, dtype=np.int64), cnt)
    pos = np.arange(total, dtype=np.int64) + np.repeat(start - (np.cumsum(cnt) - cnt), cnt)
    return local, M.indices[pos].astype(np.int64), M.data[pos]


def patch_rows(
    d1T: sp.csr_matrix, C: np.ndarray, P: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``D = d1ᵀ[C, P]`` as COO ``(row in C, column in P, value)``, in ``D``'s CSR order.

    Parameters
    ----------
    d1T : csr_matrix, shape (|E|, |F|)
        Sorted indices.
    C : (m,) int
        Edges.
    P : (p,) int, sorted
        Faces.
    """
    loc = np.full(d1T.shape[1], -1, dtype=np.int64)
    loc[P] = np.arange(P.size, dtype=np.int64)
    r, c, v = rows_coo(d1T, C)
    lc = loc[c]
    keep = lc >= 0
    return r[keep], lc[keep], v[keep]


def patch_system(
    d1T: sp.csr_matrix,
    G: sp.csr_matrix,
    theta: np.ndarray,
    bound: np.ndarray,
    C: np.ndarray,
    P: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[sp.csc_matrix, np.ndarray, int, int]:
    """Clarabel's ``(A, b, n_eq, n_in)`` for the patch QP on faces ``P``, edges ``C``.

    The rows are the generator constraints ``G d1ᵀ β = 0`` that touch the patch (zero
    cone), then ``d1ᵀβ ≤ b − θ`` and ``−d1ᵀβ ≤ b + θ`` on ``C`` (nonnegative cone): the
    matrix ``[G_C D; D; −D]``, ``D = d1ᵀ[C, P]``, assembled from the index arrays in one
    construction (per-frame scipy slicing and stacking cost more than the QP on small
    meshes).

    Parameters
    ----------
    d1T : csr_matrix, shape (|E|, |F|)
        ``d1ᵀ`` with sorted indices.
    G : csr_matrix, shape (2g, |E|)
        The generator cycles.
    theta, bound : (|E|,) float
        The frame's connection and the bound of every edge (radians).
    C : (m,) int
        The constrained edges.
    P : (p,) int, sorted
        The patch's faces (the unknowns, in this order).
    rows : tuple, optional
        :func:`patch_rows` of ``(d1T, C, P)`` when already computed.

    Returns
    -------
    A : csc_matrix, shape (n_eq + 2m, p)
        Sorted indices; the same matrix as scipy's ``vstack([G_C D, D, −D])``.
    b : (n_eq + 2m,) float
    n_eq, n_in : int
        Equality rows (first) and inequality rows.
    """
    r, lc, v = patch_rows(d1T, C, P) if rows is None else rows
    m = C.size
    eq_r = eq_c = eq_v = np.zeros(0)
    n_eq = 0
    GD = patch_equalities(G, C, patch_matrix((r, lc, v), m, P.size))
    if GD is not None:
        n_eq = GD.shape[0]
        eq_r, eq_c, eq_v = GD.row, GD.col, GD.data
    ri = np.concatenate([eq_r, n_eq + r, n_eq + m + r]).astype(np.int64)
    cols = np.concatenate([eq_c, lc, lc]).astype(np.int64)
    vals = np.concatenate([eq_v, v, -v]).astype(float)
    A = sp.csc_matrix((vals, (ri, cols)), shape=(n_eq + 2 * m, P.size))
    A.sort_indices()
    bc = bound[C]
    b = np.concatenate([np.zeros(n_eq), bc - theta[C], bc + theta[C]])
    return A, b, n_eq, 2 * m


def patch_matrix(
    rows: tuple[np.ndarray, np.ndarray, np.ndarray], m: int, p: int
) -> sp.csr_matrix:
    """``D = d1ᵀ[C, P]`` as CSR ``(m, p)`` (sorted indices) from :func:`patch_rows`' COO.

    The COO is in ``D``'s CSR order, so the matrix is built without sorting.
    """
    r, lc, v = rows
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=m), out=indptr[1:])
    return sp.csr_matrix((v, lc, indptr), shape=(m, p))


def patch_equalities(G: sp.csr_matrix, C: np.ndarray, D: sp.csr_matrix) -> sp.coo_matrix | None:
    """The generator constraints ``G_C D`` that touch the patch (its nonzero rows), COO.

    ``None`` when there are none (genus 0, or no generator cycle through ``C``).
    """
    if not G.shape[0]:
        return None
    GD = (G[:, C] @ D).tocsr()
    GD.eliminate_zeros()
    keep = np.flatnonzero(np.diff(GD.indptr) > 0)
    if keep.size == 0:
        return None
    return GD[keep].tocoo()


def circulation(d0T: sp.csr_matrix, theta: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """``(d0ᵀθ)[verts]`` from those rows of ``d0ᵀ`` only (the same sums, in the same order).

    Parameters
    ----------
    d0T : csr_matrix, shape (|V|, |E|)
        Sorted indices.
    theta : (|E|,) float
    verts : (k,) int
    """
    r, c, v = rows_coo(d0T, verts)
    return np.bincount(r, weights=v * theta[c], minlength=verts.size)


def grow(adj: sp.csr_matrix, verts: np.ndarray, rings: int) -> np.ndarray:
    """``verts`` and every vertex within ``rings`` edges of them (sorted).

    Parameters
    ----------
    adj : csr_matrix, shape (|V|, |V|)
        Vertex adjacency.
    verts : (k,) int
    rings : int
    """
    for _ in range(rings):
        _, nb, _ = rows_coo(adj, verts)
        verts = members(np.concatenate([verts, nb]), adj.shape[0])  # np.union1d's
    return verts
