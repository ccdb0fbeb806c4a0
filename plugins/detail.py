"""Detail interpolators (eq. 8): ``closed`` (closed form, DESIGN §4) and ``cg`` (the paper).

Thin adapters over :func:`polarinterp.pipeline.detail.interpolate_detail`; ``(ψ_v, α)``
come with the problem (or are split back out of its smooth connection,
:func:`polarinterp.plugins._common.connection_parts`). They agree to 1e-8.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from polarinterp.plugins._common import connection_parts
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.stages.detail_interpolator import (
    DetailInterpolator,
    DetailProblem,
    DetailSequence,
)

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["CGDetail", "CGDetailOptions", "ClosedDetail", "ClosedDetailOptions"]


class ClosedDetailOptions(BaseModel):
    """Options of ``closed`` (none: one factorisation, n solves)."""

    model_config = ConfigDict(extra="forbid")


class CGDetailOptions(BaseModel):
    """Options of ``cg``.

    Attributes
    ----------
    tol : float, default 1e-13
        Relative residual of the stacked normal equations.
    max_iter : int or None, default None
        Iteration cap.
    preconditioner : bool, default True
        Block preconditioner.
    """

    model_config = ConfigDict(extra="forbid")

    tol: float = Field(default=1e-13, gt=0)
    max_iter: int | None = Field(default=None, ge=1)
    preconditioner: bool = True


def _interp(mesh: TriMesh, problem: DetailProblem, method: str, **kw: object) -> DetailSequence:
    from polarinterp.pipeline.detail import interpolate_detail

    psi_v, alpha = connection_parts(mesh, problem)
    dr = interpolate_detail(
        mesh,
        psi_v,
        alpha,
        np.asarray(problem.psi_f_start, dtype=float),
        np.asarray(problem.psi_f_end, dtype=float),
        method=method,
        **kw,  # type: ignore[arg-type]
    )
    return DetailSequence(
        psi_f=np.asarray(dr.psi_f, dtype=float),
        objective=float(dr.objective),
        status="optimal",
        iterations=int(dr.iterations),
    )


class ClosedDetail(DetailInterpolator):
    """Eq. 8 in closed form: lerp of the least-squares face potentials (DESIGN §4)."""

    name: ClassVar[str] = "closed"
    Options: ClassVar[type[BaseModel]] = ClosedDetailOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def interpolate(self, mesh: TriMesh, problem: DetailProblem) -> DetailSequence:
        """Smoothest-in-time detail function (see :class:`DetailInterpolator`)."""
        return _interp(mesh, problem, "closed")


class CGDetail(DetailInterpolator):
    """Eq. 8 by conjugate gradients on the stacked normal equations (the paper)."""

    name: ClassVar[str] = "cg"
    Options: ClassVar[type[BaseModel]] = CGDetailOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "iterative"})

    def interpolate(self, mesh: TriMesh, problem: DetailProblem) -> DetailSequence:
        """Smoothest-in-time detail function by CG."""
        o = self.options
        return _interp(
            mesh,
            problem,
            "cg",
            tol=o.tol,
            max_iter=o.max_iter,  # type: ignore[attr-defined]
            preconditioner=o.preconditioner,
        )  # type: ignore[attr-defined]
