"""Detail interpolators (eq. 8): ``closed`` (closed form, DESIGN §4) and ``cg`` (the paper).

Thin adapters over :func:`polarinterp.pipeline.detail.interpolate_detail`; ``(ψ_v, α)``
come with the problem (or are split back out of its smooth connection,
:func:`polarinterp.plugins._common.connection_parts`). They agree to 1e-8.

Both then keep every frame's connection legal (option ``legalize``, on by default; off in
``configs/paper.yaml``): where an interior edge's rotation reaches ``π/N`` the detail
function gets the smallest local correction that brings it under ``(1 − margin) π/N``
(:mod:`polarinterp.pipeline.legalize`), so that the field shows principal matching
exactly the prescribed singularities.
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

__all__ = ["CGDetail", "CGDetailOptions", "ClosedDetail", "ClosedDetailOptions", "LegalizeOptions"]


class LegalizeOptions(BaseModel):
    """Options shared by both detail interpolators.

    Attributes
    ----------
    legalize : bool, default True
        Correct the detail function where an edge's rotation reaches ``π/N``
        (:func:`polarinterp.pipeline.legalize.legalize_detail`); the paper does not.
    margin : float, default 0.05
        Corrected edges end at ``(1 − margin) π/N``.
    """

    model_config = ConfigDict(extra="forbid")

    legalize: bool = True
    margin: float = Field(default=0.05, ge=0.0, lt=1.0)


class ClosedDetailOptions(LegalizeOptions):
    """Options of ``closed`` (one factorisation, n solves; plus :class:`LegalizeOptions`)."""


class CGDetailOptions(LegalizeOptions):
    """Options of ``cg`` (plus :class:`LegalizeOptions`).

    Attributes
    ----------
    tol : float, default 1e-13
        Relative residual of the stacked normal equations.
    max_iter : int or None, default None
        Iteration cap.
    preconditioner : bool, default True
        Block preconditioner.
    """

    tol: float = Field(default=1e-13, gt=0)
    max_iter: int | None = Field(default=None, ge=1)
    preconditioner: bool = True


def _objective(mesh: TriMesh, connection: np.ndarray, psi_f: np.ndarray) -> float:
    """Eq. 8's ``½ Σ_k ‖θ^k − θ^{k−1}‖²`` on interior edges, two frames at a time."""
    inner = mesh.interior_edges
    d1T = mesh.d1.T
    prev = (connection[0] + d1T @ psi_f[0])[inner]
    total = 0.0
    for k in range(1, psi_f.shape[0]):
        cur = (connection[k] + d1T @ psi_f[k])[inner]
        total += float(((cur - prev) ** 2).sum())
        prev = cur
    return 0.5 * total


def _interp(
    mesh: TriMesh,
    problem: DetailProblem,
    method: str,
    options: LegalizeOptions,
    **kw: object,
) -> DetailSequence:
    from polarinterp.errors import InputError
    from polarinterp.pipeline.detail import interpolate_detail
    from polarinterp.pipeline.subedge import legalize_with_offsets

    psi_v, alpha = connection_parts(mesh, problem)
    dr = interpolate_detail(
        mesh,
        psi_v,
        alpha,
        np.asarray(problem.psi_f_start, dtype=float),
        np.asarray(problem.psi_f_end, dtype=float),
        method=method,
        offsets=getattr(problem, "offsets", None),
        **kw,  # type: ignore[arg-type]
    )
    psi_f = np.asarray(dr.psi_f, dtype=float)
    objective = float(dr.objective)
    legal = None
    if options.legalize:
        if problem.N is None:
            raise InputError(
                f"detail_interpolator ({method}): legalize needs the symmetry order "
                "(DetailProblem.N); pass it or set legalize: false"
            )
        conn = np.asarray(problem.connection)
        lr, dropped = legalize_with_offsets(
            mesh, int(problem.N), conn, psi_f, getattr(problem, "offsets", None),
            margin=options.margin,
        )
        psi_f, legal = lr.psi_f, lr.to_dict()
        if dropped:
            legal["sub_edge_dropped"] = dropped
        if lr.corrected:  # the objective of what is returned (eq. 8 at the corrected ψ_f)
            legal["objective_before"] = float(getattr(dr, "optimum", dr.objective))
            objective = _objective(mesh, conn, psi_f)
    return DetailSequence(
        psi_f=psi_f,
        objective=objective,
        status="optimal",
        iterations=int(dr.iterations),
        legalization=legal,
    )


class ClosedDetail(DetailInterpolator):
    """Eq. 8 in closed form: lerp of the least-squares face potentials (DESIGN §4)."""

    name: ClassVar[str] = "closed"
    Options: ClassVar[type[BaseModel]] = ClosedDetailOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def interpolate(self, mesh: TriMesh, problem: DetailProblem) -> DetailSequence:
        """Smoothest-in-time detail function (see :class:`DetailInterpolator`)."""
        return _interp(mesh, problem, "closed", self.options)  # type: ignore[arg-type]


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
            o,  # type: ignore[arg-type]
            tol=o.tol,
            max_iter=o.max_iter,  # type: ignore[attr-defined]
            preconditioner=o.preconditioner,
        )  # type: ignore[attr-defined]
