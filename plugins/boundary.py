"""Boundary optimizers (eq. 6): ``exact`` (sine transform + one KKT) and ``cg`` (Appendix A).

Thin adapters over :func:`polarinterp.pipeline.boundary.interpolate_potential`. The
keyframe potentials are the problem's (the preprocessor's ``ψ_v``, passed by the
runner) or recovered from the keyframe curvatures, ``ψ = Δ0⁺(K − K̄)``
(:func:`polarinterp.pipeline.boundary.lap_pinv`), equal up to rounding. Both solve
the same problem; they agree to 1e-6 on the shared meshes (tested in the pipeline
suite).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.stages.boundary_optimizer import (
    BoundaryOptimizer,
    BoundaryProblem,
    PotentialSequence,
)

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["CGBoundary", "CGBoundaryOptions", "ExactBoundary", "ExactBoundaryOptions"]


class ExactBoundaryOptions(BaseModel):
    """Options of ``exact``.

    Attributes
    ----------
    gram : {"schur", "dense"}, default "schur"
        How ``G⁻¹`` is applied: the bi-Laplacian Schur complement plus a rank-one term
        (no dense matrix), or a Cholesky of the dense Gram matrix.
    """

    model_config = ConfigDict(extra="forbid")

    gram: Literal["schur", "dense"] = "schur"


class CGBoundaryOptions(BaseModel):
    """Options of ``cg`` (constrained CG, Shariff 1995).

    Attributes
    ----------
    tol : float, default 1e-16
        Stopping ratio on the squared preconditioned gradient (the paper used 1e-5).
    max_iter : int or None, default None
        Iteration cap (``None``: ``10 · n_b · (n − 1)``).
    precondition : bool, default True
        Spatial (bi-Laplacian Schur complement) preconditioner; ``False`` is closest
        to the paper's Algorithm 1 (ablations only: it stalls on real meshes).
    """

    model_config = ConfigDict(extra="forbid")

    tol: float = Field(default=1e-16, gt=0)
    max_iter: int | None = Field(default=None, ge=1)
    precondition: bool = True


def _optimize(
    mesh: TriMesh, problem: BoundaryProblem, method: str, **kw: object
) -> PotentialSequence:
    from polarinterp.pipeline.boundary import interpolate_potential, lap_pinv
    from polarinterp.pipeline.splatting import Splat

    sched = problem.schedule
    splat = Splat(
        times=np.asarray(sched.times, dtype=float),
        vertex=np.asarray(sched.vertex_indices, dtype=np.int64),
        budget=np.asarray(sched.boundary_budget, dtype=np.int64),
        paths=[],
        sub_edge=getattr(sched, "sub_edge", None),
    )
    Kbar = mesh.angle_defect
    psi0, psi1 = (
        lap_pinv(mesh, np.asarray(K, dtype=float) - Kbar) if psi is None else np.asarray(psi)
        for psi, K in (
            (problem.psi_start, problem.curvature_start),
            (problem.psi_end, problem.curvature_end),
        )
    )
    br = interpolate_potential(mesh, problem.N, splat, psi0, psi1, method=method, **kw)  # type: ignore[arg-type]
    return PotentialSequence(
        psi_v=br.psi_v,
        curvature=br.K,
        objective=float(br.objective),
        status="optimal",
        iterations=int(br.iterations),
        residual=float(br.residual),
    )


class ExactBoundary(BoundaryOptimizer):
    """Eq. 6 exactly: discrete sine transform in time, one KKT factorisation (DESIGN §4)."""

    name: ClassVar[str] = "exact"
    Options: ClassVar[type[BaseModel]] = ExactBoundaryOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def optimize(self, mesh: TriMesh, problem: BoundaryProblem) -> PotentialSequence:
        """Smoothest-in-time ``ψ_v`` (see :class:`BoundaryOptimizer`)."""
        return _optimize(mesh, problem, "exact", gram=self.options.gram)  # type: ignore[attr-defined]


class CGBoundary(BoundaryOptimizer):
    """Eq. 6 by linearly constrained conjugate gradients (the paper's Appendix A)."""

    name: ClassVar[str] = "cg"
    Options: ClassVar[type[BaseModel]] = CGBoundaryOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "iterative"})

    def optimize(self, mesh: TriMesh, problem: BoundaryProblem) -> PotentialSequence:
        """Smoothest-in-time ``ψ_v`` by constrained CG."""
        o = self.options
        return _optimize(
            mesh,
            problem,
            "cg",
            tol=o.tol,
            max_iter=o.max_iter,  # type: ignore[attr-defined]
            precondition=o.precondition,
        )  # type: ignore[attr-defined]
