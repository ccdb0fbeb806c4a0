"""Generator solvers (eq. 7): ``dp`` (exact chain DP), ``greedy`` (the paper), ``fixed``.

Thin adapters over :func:`polarinterp.pipeline.generators.interpolate_generators`,
fed the problem's ``θ_exact`` and the singularities' generator crossings directly.
Genus 0: empty ``(n+1, 0)`` arrays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.stages.generator_solver import (
    GeneratorProblem,
    GeneratorSequence,
    GeneratorSolver,
)

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = [
    "DPGenerators",
    "DPOptions",
    "FixedGenerators",
    "GeneratorOptions",
    "GreedyGenerators",
    "NoGeneratorOptions",
]


class GeneratorOptions(BaseModel):
    """Options of ``greedy`` and ``fixed``.

    Attributes
    ----------
    changes : {"once", "free"}, default "once"
        ``once``: the generator indices follow the singularities' crossings of the
        cycles, and a cycle whose keyframe indices differ by more than its crossings
        changes once (``docs/continuity.md``); ``free``: eq. 7's integers unconstrained.
    forced_at : {"middle", "objective"}, default "middle"
        ``changes: once``: the forced changes happen in the first frame with
        ``t ≥ 1/2`` (stable in the number of frames), or where eq. 7's objective puts
        them (``dp`` exactly, ``greedy`` by rounding; ``fixed`` always uses the middle).
    """

    model_config = ConfigDict(extra="forbid")

    changes: Literal["once", "free"] = "once"
    forced_at: Literal["middle", "objective"] = "middle"


#: The former name (the options of ``greedy`` and ``fixed`` used to be empty).
NoGeneratorOptions = GeneratorOptions


class DPOptions(GeneratorOptions):
    """Options of ``dp``.

    Attributes
    ----------
    changes : {"once", "free"}, default "once"
        See :class:`GeneratorOptions`.
    radius : int, default 0
        ``changes: free``: extra integers on each side of the relaxed solution's
        floor/ceil per frame.
    max_candidates : int, default 4096
        ``changes: free``: cap on the box candidates per frame (beyond it: roundings,
        greedy and ends).
    """

    radius: int = Field(default=0, ge=0)
    max_candidates: int = Field(default=4096, ge=1)


def _solve(
    mesh: TriMesh, problem: GeneratorProblem, method: str, **kw: object
) -> GeneratorSequence:
    from polarinterp.pipeline.generators import interpolate_generators

    crossings = getattr(problem, "crossings", None)
    gr = interpolate_generators(
        mesh,
        problem.N,
        None,
        np.asarray(problem.indices_start, dtype=np.int64),
        np.asarray(problem.indices_end, dtype=np.int64),
        method=method,  # type: ignore[arg-type]
        theta_exact=np.asarray(problem.theta_exact, dtype=float),
        crossings=None if crossings is None else np.asarray(crossings, dtype=np.int64),
        **kw,  # type: ignore[arg-type]
    )
    return GeneratorSequence(
        alpha=np.asarray(gr.alpha, dtype=float),
        indices=np.asarray(gr.indices, dtype=np.int64),
        objective=float(gr.objective),
        relaxed_objective=float(gr.relaxed_objective),
    )


class DPGenerators(GeneratorSolver):
    """Exact dynamic program over the time chain (within candidate roundings)."""

    name: ClassVar[str] = "dp"
    Options: ClassVar[type[BaseModel]] = DPOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices and harmonic coefficients (see :class:`GeneratorSolver`)."""
        o = self.options
        return _solve(
            mesh,
            problem,
            "dp",
            changes=o.changes,  # type: ignore[attr-defined]
            forced_at=o.forced_at,  # type: ignore[attr-defined]
            radius=o.radius,  # type: ignore[attr-defined]
            max_candidates=o.max_candidates,  # type: ignore[attr-defined]
        )


class GreedyGenerators(GeneratorSolver):
    """Greedy rounding of the relaxation (the paper, §7)."""

    name: ClassVar[str] = "greedy"
    Options: ClassVar[type[BaseModel]] = GeneratorOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices by greedy rounding."""
        o = self.options
        return _solve(mesh, problem, "greedy", changes=o.changes, forced_at=o.forced_at)  # type: ignore[attr-defined]


class FixedGenerators(GeneratorSolver):
    """Forced changes at t = 1/2 (``free``: start indices before, end indices after; ablation)."""

    name: ClassVar[str] = "fixed"
    Options: ClassVar[type[BaseModel]] = GeneratorOptions

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Generator indices that follow the crossings, forced changes at t = 1/2."""
        return _solve(mesh, problem, "fixed", changes=self.options.changes)  # type: ignore[attr-defined]
