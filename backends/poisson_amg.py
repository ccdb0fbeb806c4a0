r"""Algebraic multigrid (pyamg): smoothed aggregation ("amg-sa") and Ruge–Stüben ("amg-rs").

Solves :math:`(A_{FF}+\varepsilon I)x_F = b_F` (see :mod:`polarinterp.backend_kinds.poisson`)
column by column to :math:`\|b - Ax\| \le \mathrm{tol}\,\|b\|`. ``prepare`` builds the
multigrid hierarchy once; each solve runs multigrid cycles, by default as the
preconditioner of pyamg's own CG (``accel="cg"``), or stand-alone (``accel="none"``).
Memory is :math:`O(\mathrm{nnz})` — the choice for systems too large to factor.
Complex Hermitian systems go through the real :math:`2n` embedding.
Non-convergence raises :class:`~polarinterp.errors.SolverError` (``iteration_limit``).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from polarinterp.backends.poisson_cg import build_amg
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.poisson import IterativeFactor, PoissonSolver, real_embedding

__all__ = ["AMGRugeStuben", "AMGSmoothedAggregation"]


class AMGOptions(BaseModel):
    """Options of the pyamg backends.

    Attributes
    ----------
    tol : float
        Relative residual tolerance.
    maxiter : int
        Iteration (cycle) limit per right-hand side.
    accel : {"cg", "none"}
        Krylov acceleration of the cycles (``"none"``: AMG as a stand-alone solver).
    cycle : {"V", "W", "F"}
        Multigrid cycle.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    tol: float = Field(1e-8, gt=0.0, lt=1.0)
    maxiter: int = Field(500, ge=1)
    accel: Literal["cg", "none"] = "cg"
    cycle: Literal["V", "W", "F"] = "V"


class _AMGBase(PoissonSolver):
    capabilities: ClassVar[frozenset[str]] = frozenset({"spd", "complex", "iterative"})
    requires: ClassVar[tuple[str, ...]] = ("pyamg",)
    extra: ClassVar[str | None] = "pyamg"
    Options: ClassVar[type[BaseModel]] = AMGOptions
    options: AMGOptions
    _method: ClassVar[str]

    def _factor(self, A: sp.csr_matrix, *, check_singular: bool) -> IterativeFactor:
        embed = bool(np.iscomplexobj(A.data))
        R = real_embedding(A) if embed else A
        ml = build_amg(type(self), R, self._method)
        opts = self.options
        accel = None if opts.accel == "none" else opts.accel

        def solve_one(b: NDArray) -> tuple[NDArray, int, int]:
            residuals: list[float] = []
            x, info = ml.solve(  # type: ignore[attr-defined]
                b,
                tol=opts.tol,
                maxiter=opts.maxiter,
                cycle=opts.cycle,
                accel=accel,
                residuals=residuals,
                return_info=True,
            )
            return np.asarray(x), int(info), max(len(residuals) - 1, 0)

        return IterativeFactor(A, solve_one, name=self.name, tol=opts.tol, embed=embed)


class AMGSmoothedAggregation(_AMGBase):
    """pyamg smoothed aggregation (``smoothed_aggregation_solver``), CG-accelerated by default.

    Capabilities: ``spd``, ``complex`` (real embedding), ``iterative``.
    """

    name: ClassVar[str] = "amg-sa"
    _method: ClassVar[str] = "sa"


class AMGRugeStuben(_AMGBase):
    """pyamg classical Ruge–Stüben AMG (``ruge_stuben_solver``), CG-accelerated by default.

    Capabilities: ``spd``, ``complex`` (real embedding), ``iterative``.
    """

    name: ClassVar[str] = "amg-rs"
    _method: ClassVar[str] = "rs"
