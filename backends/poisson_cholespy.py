r"""Sparse Cholesky :math:`A = LL^\top` with cholespy (CHOLMOD-based, self-contained wheel).

Solves :math:`(A_{FF}+\varepsilon I)X_F = B_F` (see :mod:`polarinterp.backend_kinds.poisson`)
with one factorisation in ``prepare`` and two triangular solves per call, all
columns at once. Requires a positive *definite* reduced system (pin or regularise
a Laplacian). Complex Hermitian systems are solved through the real symmetric
:math:`2n\times 2n` embedding :func:`~polarinterp.backend_kinds.poisson.real_embedding`.

Install: ``pip install 'polarinterp[fast]'`` (the ``cholespy`` package).
"""

from __future__ import annotations

import time
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from pydantic import BaseModel

from polarinterp.backend_kinds.poisson import (
    PoissonInfo,
    PoissonSolver,
    probe_singular,
    real_embedding,
    relative_residuals,
)
from polarinterp.errors import SolverError
from polarinterp.options import NoOptions
from polarinterp.status import SolveStatus

__all__ = ["Cholespy"]


class _CholFactor:
    def __init__(self, A: sp.csr_matrix, chol: object, complex_: bool, name: str) -> None:
        self._A = A
        self._chol = chol
        self._complex = complex_
        self._name = name

    def _raw_solve(self, B: NDArray) -> NDArray:
        if self._complex:
            m = B.shape[0]
            Br = np.ascontiguousarray(np.vstack([B.real, B.imag]), dtype=np.float64)
            Xr = np.empty_like(Br)
            self._chol.solve(Br, Xr)  # type: ignore[attr-defined]
            return Xr[:m] + 1j * Xr[m:]
        Bc = np.ascontiguousarray(B, dtype=np.float64)
        X = np.empty_like(Bc)
        self._chol.solve(Bc, X)  # type: ignore[attr-defined]
        return X

    def solve_unchecked(self, B: NDArray) -> NDArray:
        """The solutions without residuals (:meth:`PreparedPoisson.solve`, ``checked=False``)."""
        return self._raw_solve(B)

    def solve(self, B: NDArray) -> tuple[NDArray, PoissonInfo]:
        t0 = time.perf_counter()
        X = self._raw_solve(B)
        res = relative_residuals(self._A, X, B)
        ok = bool(np.all(np.isfinite(res)))
        return X, PoissonInfo(
            status=SolveStatus.OPTIMAL if ok else SolveStatus.ERROR,
            raw_status="cholmod" if ok else "cholmod: non-finite solution",
            solver=self._name,
            residuals=res,
            iterations=np.zeros(B.shape[1], dtype=np.int64),
            time=time.perf_counter() - t0,
        )


class Cholespy(PoissonSolver):
    """Sparse Cholesky via cholespy (fastest real factorisation measured here).

    Capabilities: ``spd``, ``complex`` (real embedding), ``multi_rhs``, ``direct``.
    Options: none.
    """

    name: ClassVar[str] = "cholespy"
    capabilities: ClassVar[frozenset[str]] = frozenset({"spd", "complex", "multi_rhs", "direct"})
    requires: ClassVar[tuple[str, ...]] = ("cholespy",)
    extra: ClassVar[str | None] = "fast"
    Options: ClassVar[type[BaseModel]] = NoOptions

    def _factor(self, A: sp.csr_matrix, *, check_singular: bool) -> _CholFactor:
        cholespy = self._import("cholespy")
        is_complex = np.iscomplexobj(A.data)
        M = real_embedding(A) if is_complex else A
        M = sp.csr_matrix(M)
        M.sort_indices()
        if M.shape[0] == 0:
            raise SolverError(f"poisson backend '{self.name}': empty system")
        try:
            chol = cholespy.CholeskySolverD(
                M.shape[0],
                M.indptr.astype(np.int32),
                M.indices.astype(np.int32),
                np.ascontiguousarray(M.data, dtype=np.float64),
                cholespy.MatrixType.CSR,
            )
        except (RuntimeError, ValueError) as err:
            raise SolverError(
                f"poisson backend '{self.name}': Cholesky factorisation failed ({err}): A is "
                "singular or indefinite; pass pin=<index> or regularization=<eps>"
            ) from err
        factor = _CholFactor(A, chol, is_complex, self.name)
        if check_singular:
            probe_singular(A, factor._raw_solve, self.name)
        return factor
