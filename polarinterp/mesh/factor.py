"""Factorise a singular PSD system once, with pinned unknowns, through a Poisson backend.

The mesh core needs a handful of Poisson solves (``Δ0`` and the face Laplacians) that
are factorised once per mesh and reused for every field and frame. They go through the
swappable :class:`polarinterp.solvers.poisson.PoissonSolver` backends; the default is
:func:`default_poisson` (``scipy-metis`` when pymetis is installed, else ``cholespy``,
else ``scipy-direct``; see ``docs/backends.md`` for the measurements). Each solve adds
iterative refinement: clamped cotan weights can make ``Δ0`` ill-conditioned, and the
polar round trip needs residuals near machine precision.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from polarinterp.solvers.poisson import PoissonSolver


def default_poisson() -> PoissonSolver:
    """The fastest installed direct backend: ``scipy-metis``, ``cholespy``, ``scipy-direct``."""
    from polarinterp.backends.catalog import get_backend

    for name in ("scipy-metis", "cholespy", "scipy-direct"):
        cls = get_backend("poisson", name)
        if cls.available():
            return cls()
    raise AssertionError("scipy-direct is always available")  # pragma: no cover


def resolve_poisson(poisson: PoissonSolver | str | None) -> PoissonSolver:
    """A backend instance from an instance, a built-in name, or ``None`` (the default)."""
    if poisson is None:
        return default_poisson()
    if isinstance(poisson, str):
        from polarinterp.backends.catalog import get_backend

        return get_backend("poisson", poisson)()
    return poisson


class PinnedFactor:
    """``A x = b`` with the unknowns in ``pinned`` fixed to zero, factorised once.

    Parameters
    ----------
    A : (n, n) sparse, symmetric positive semi-definite
        Its kernel must be spanned by vectors supported on ``pinned`` plus the
        constraint ``x[pinned] = 0`` (e.g. a connected Laplacian with one pin).
    pinned : (k,) int
        Unknowns fixed to zero (their rows of ``b`` are ignored).
    poisson : PoissonSolver, optional
        Backend (default :func:`default_poisson`).
    refine : int
        Maximum steps of iterative refinement per solve (stops when the residual stops
        decreasing or reaches ``1e-15 · max|b|``).
    """

    def __init__(
        self,
        A: sp.spmatrix,
        pinned: np.ndarray,
        poisson: PoissonSolver | None = None,
        refine: int = 3,
    ) -> None:
        self.n = A.shape[0]
        pins = np.unique(np.asarray(pinned, dtype=np.int64))
        keep = np.ones(self.n, dtype=bool)
        keep[pins] = False
        self.keep = np.flatnonzero(keep)
        self._A = sp.csr_matrix(A)
        self._prepared = (poisson or default_poisson()).prepare(self._A, pin=pins)
        self.refine = refine
        self.solver = self._prepared.solver

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve for one ``(n,)`` or many ``(n, k)`` right-hand sides."""
        b = np.asarray(b)
        x = self._prepared.solve(b)
        bk = b[self.keep]
        scale = max(float(np.abs(bk).max(initial=0.0)), 1e-300)
        res = np.zeros_like(x)
        res[self.keep] = bk - (self._A @ x)[self.keep]
        err = float(np.abs(res).max(initial=0.0))
        for _ in range(self.refine):
            if err <= 1e-15 * scale:
                break
            x_new = x + self._prepared.solve(res)
            res_new = np.zeros_like(x)
            res_new[self.keep] = bk - (self._A @ x_new)[self.keep]
            err_new = float(np.abs(res_new).max(initial=0.0))
            if err_new >= err:
                break
            x, res, err = x_new, res_new, err_new
        return x
