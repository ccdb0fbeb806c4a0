r"""Conjugate gradients (``scipy.sparse.linalg.cg``), plain or AMG-preconditioned.

Solves :math:`(A_{FF}+\varepsilon I)x_F = b_F` (see :mod:`polarinterp.backend_kinds.poisson`)
column by column to the relative residual :math:`\|b - Ax\| \le \mathrm{tol}\,\|b\|`.
Nothing is factored; ``prepare`` builds only the preconditioner (a Jacobi diagonal,
or a pyamg hierarchy for ``"cg-amg"``). Non-convergence within ``maxiter`` raises
:class:`~polarinterp.errors.SolverError` with status ``iteration_limit``.

Plain CG works on complex Hermitian systems directly; ``"cg-amg"`` uses the real
:math:`2n` embedding (pyamg's hierarchies are built for real matrices here).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.poisson import IterativeFactor, PoissonSolver, real_embedding

__all__ = ["ConjugateGradient", "ConjugateGradientAMG"]


class CGOptions(BaseModel):
    """Options of :class:`ConjugateGradient`.

    Attributes
    ----------
    tol : float
        Relative residual tolerance.
    maxiter : int
        Iteration limit per right-hand side.
    preconditioner : {"jacobi", "none"}
        Diagonal (Jacobi) scaling or none.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    tol: float = Field(1e-8, gt=0.0, lt=1.0)
    maxiter: int = Field(20000, ge=1)
    preconditioner: Literal["jacobi", "none"] = "jacobi"


class CGAMGOptions(BaseModel):
    """Options of :class:`ConjugateGradientAMG`.

    Attributes
    ----------
    tol : float
        Relative residual tolerance.
    maxiter : int
        CG iteration limit per right-hand side.
    amg : {"sa", "rs"}
        pyamg smoothed aggregation or Ruge–Stüben hierarchy as preconditioner.
    cycle : {"V", "W", "F"}
        Multigrid cycle of one preconditioner application.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    tol: float = Field(1e-8, gt=0.0, lt=1.0)
    maxiter: int = Field(2000, ge=1)
    amg: Literal["sa", "rs"] = "sa"
    cycle: Literal["V", "W", "F"] = "V"


def _cg_one(A: sp.csr_matrix, M: object, tol: float, maxiter: int):
    from scipy.sparse.linalg import cg

    def solve_one(b: NDArray) -> tuple[NDArray, int, int]:
        count = [0]

        def cb(_xk: NDArray) -> None:
            count[0] += 1

        x, info = cg(A, b, rtol=tol, atol=0.0, maxiter=maxiter, M=M, callback=cb)
        return x, int(info), count[0]

    return solve_one


class ConjugateGradient(PoissonSolver):
    """Plain / Jacobi-preconditioned CG (scipy). No setup cost, slow on large meshes.

    Capabilities: ``spd``, ``complex``, ``iterative``.
    """

    name: ClassVar[str] = "cg"
    capabilities: ClassVar[frozenset[str]] = frozenset({"spd", "complex", "iterative"})
    requires: ClassVar[tuple[str, ...]] = ("scipy",)
    extra: ClassVar[str | None] = "scipy"
    Options: ClassVar[type[BaseModel]] = CGOptions
    options: CGOptions
    options: CGOptions

    def _factor(self, A: sp.csr_matrix, *, check_singular: bool) -> IterativeFactor:
        M = None
        if self.options.preconditioner == "jacobi":
            d = A.diagonal().real
            d = np.where(d > 0, d, 1.0)
            M = sp.diags(1.0 / d).tocsr()
        return IterativeFactor(
            A,
            _cg_one(A, M, self.options.tol, self.options.maxiter),
            name=self.name,
            tol=self.options.tol,
        )


def build_amg(cls: type[PoissonSolver], A: sp.csr_matrix, method: str) -> object:
    """pyamg hierarchy (``"sa"`` smoothed aggregation, ``"rs"`` Ruge–Stüben) of real ``A``."""
    pyamg = cls._import("pyamg")
    if method == "sa":
        return pyamg.smoothed_aggregation_solver(A, symmetry="symmetric")
    return pyamg.ruge_stuben_solver(A)


class ConjugateGradientAMG(PoissonSolver):
    """scipy CG preconditioned by one pyamg cycle (SA or RS hierarchy built in ``prepare``).

    Capabilities: ``spd``, ``complex`` (real embedding), ``iterative``.
    """

    name: ClassVar[str] = "cg-amg"
    capabilities: ClassVar[frozenset[str]] = frozenset({"spd", "complex", "iterative"})
    requires: ClassVar[tuple[str, ...]] = ("scipy", "pyamg")
    extra: ClassVar[str | None] = "pyamg"
    Options: ClassVar[type[BaseModel]] = CGAMGOptions
    options: CGAMGOptions
    options: CGAMGOptions

    def _factor(self, A: sp.csr_matrix, *, check_singular: bool) -> IterativeFactor:
        embed = bool(np.iscomplexobj(A.data))
        R = real_embedding(A) if embed else A
        ml = build_amg(type(self), R, self.options.amg)
        M = ml.aspreconditioner(cycle=self.options.cycle)
        return IterativeFactor(
            A,
            _cg_one(R, M, self.options.tol, self.options.maxiter),
            name=self.name,
            tol=self.options.tol,
            embed=embed,
        )
