"""Sparse direct factorisation of a singular PSD system with pinned unknowns.

The mesh core needs a handful of Poisson solves (``Δ0`` and the face Laplacians)
that are factorised once per mesh and reused for every field and frame. This is the
minimal direct solver the core uses; the swappable :mod:`polarinterp.solvers`
backends serve the pipeline stages.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class PinnedFactor:
    """``A x = b`` with the unknowns in ``pinned`` fixed to zero, factorised once.

    Parameters
    ----------
    A : (n, n) sparse, symmetric positive semi-definite
        Its kernel must be spanned by vectors supported on ``pinned`` plus the
        constraint ``x[pinned] = 0`` (e.g. a connected Laplacian with one pin).
    pinned : (k,) int
        Unknowns fixed to zero (their rows of ``b`` are ignored).
    refine : int
        Maximum steps of iterative refinement per solve (stops when the residual stops
        decreasing or reaches ``1e-15 · max|b|``).
    """

    def __init__(self, A: sp.spmatrix, pinned: np.ndarray, refine: int = 3) -> None:
        n = A.shape[0]
        keep = np.ones(n, dtype=bool)
        keep[np.asarray(pinned, dtype=np.int64)] = False
        self.n = n
        self.keep = np.flatnonzero(keep)
        A = sp.csc_matrix(A)
        sub = A[self.keep][:, self.keep].tocsc()
        self._sub = sub
        self.refine = refine
        self._lu = spla.splu(
            sub, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve for one ``(n,)`` or many ``(n, k)`` right-hand sides."""
        b = np.asarray(b)
        out = np.zeros(b.shape, dtype=np.result_type(b.dtype, float))
        rhs = np.ascontiguousarray(b[self.keep])
        x = self._lu.solve(rhs)
        # iterative refinement: clamped cotan weights can make Δ0 ill-conditioned, and the
        # polar round trip needs residuals near machine precision
        scale = max(float(np.abs(rhs).max(initial=0.0)), 1e-300)
        res = rhs - self._sub @ x
        err = float(np.abs(res).max(initial=0.0))
        for _ in range(self.refine):
            if err <= 1e-15 * scale:
                break
            x_new = x + self._lu.solve(res)
            res_new = rhs - self._sub @ x_new
            err_new = float(np.abs(res_new).max(initial=0.0))
            if err_new >= err:
                break
            x, res, err = x_new, res_new, err_new
        out[self.keep] = x
        return out
