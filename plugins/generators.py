"""Generator solvers (eq. 7): ``dp`` (exact chain DP), ``greedy`` (the paper), ``fixed``.

Thin adapters over :func:`polarinterp.pipeline.generators.interpolate_generators`,
fed the problem's ``θ_exact`` directly. Genus 0: empty ``(n+1, 0)`` arrays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.stages.generator_solver import (
    GeneratorProblem,
    GeneratorSequence,
    GeneratorSolver,
)

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["DPGenerators", "DPOptions", "FixedGenerators", "GreedyGenerators", "NoGeneratorOptions"]


class NoGeneratorOptions(BaseModel):
    """Options of ``greedy`` and ``fixed`` (none)."""

    model_config = ConfigDict(extra="forbid")


class DPOptions(BaseModel):
    """Options of ``dp``.

    Attributes
    ----------
    radius : int, default 0
        Extra integers on each side of the relaxed solution's floor/ceil per frame.
    max_candidates : int, default 4096
        Cap on the box candidates per frame (beyond it: roundings, greedy and ends).
    """

    model_config = ConfigDict(extra="forbid")

    radius: int = Field(default=0, ge=0)
    max_candidates: int = Field(default=4096, ge=1)


def _solve(mesh: TriMesh, problem: GeneratorProblem, method: str, **kw: int) -> GeneratorSequence:
    from polarinterp.pipeline.generators import interpolate_generators

    gr = interpolate_generators(
        mesh,
        problem.N,
        None,
        np.asarray(problem.indices_start, dtype=np.int64),
        np.asarray(problem.indices_end, dtype=np.int64),
        method=method,  # type: ignore[arg-type]
        theta_exact=np.asarray(problem.theta_exact, dtype=float),
        **kw,  # type: ignore[arg-type]
    )
    return GeneratorSequence(
        alpha=np.asarray(gr.alpha, dtype=float),
        indices=np.asarray(gr.indices, dtype=np.int64),
        objective=float(gr.objective),
        relaxed_objective=float(gr.relaxed_objective),
    )


class DPGenerators(GeneratorSolver):
    """Exact dynamic program over the time chain (within candidate roundings, DESIGN §4)."""

    name: ClassVar[str] = "dp"
    Options: ClassVar[type[BaseModel]] = DPOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices and harmonic coefficients (see :class:`GeneratorSolver`)."""
        o = self.options
        return _solve(mesh, problem, "dp", radius=o.radius, max_candidates=o.max_candidates)  # type: ignore[attr-defined]


class GreedyGenerators(GeneratorSolver):
    """Greedy rounding of the relaxation (the paper, §7)."""

    name: ClassVar[str] = "greedy"
    Options: ClassVar[type[BaseModel]] = NoGeneratorOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices by greedy rounding."""
        return _solve(mesh, problem, "greedy")


class FixedGenerators(GeneratorSolver):
    """Keep the start indices before t = 1/2 and the end indices after (ablation)."""

    name: ClassVar[str] = "fixed"
    Options: ClassVar[type[BaseModel]] = NoGeneratorOptions

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """End indices held (switch at t = 1/2)."""
        return _solve(mesh, problem, "fixed")
