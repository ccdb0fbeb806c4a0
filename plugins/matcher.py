"""Matchers (§5, eq. 4/5): ``lp``, ``milp``, ``cvxpy``, ``flow``.

Thin adapters over :func:`polarinterp.pipeline.matching.solve_signed_transport`. Every
one returns an integral plan (Prop. 5.1) and reports how far the solver's raw answer
was from integral (``max_fractionality``); a non-vertex optimum (e.g. an interior
point) is replaced by an integral optimum of the same problem (min-cost flow).

The site options (``loops``, ``zero_sites``) are read by the runner when it builds
the :class:`~polarinterp.stages.matcher.MatchingProblem` (see
:func:`polarinterp.run.runner.matching_sites`).
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from polarinterp.stages.matcher import Matcher, Matching, MatchingProblem

__all__ = [
    "CvxpyMatcher",
    "CvxpyMatcherOptions",
    "FlowMatcher",
    "LPMatcher",
    "MILPMatcher",
    "MatcherOptions",
]


class MatcherOptions(BaseModel):
    """Options of every built-in matcher.

    Attributes
    ----------
    loops : {"all", "nonzero"}, default "all"
        Which boundary loops are sites: every loop (a loop with index 0 at both
        keyframes can take index in and give it out again, Fig. 12), or only loops
        with a nonzero index (the paper's literal rule).
    zero_sites : {"auto", "always", "never"}, default "auto"
        Index-0 vertex sites for pair creation/annihilation: added when one keyframe
        has no site at all ("auto"), always, or never (eq. 4 literally).
    """

    model_config = ConfigDict(extra="forbid")

    loops: Literal["all", "nonzero"] = "all"
    zero_sites: Literal["auto", "always", "never"] = "auto"


class CvxpyMatcherOptions(MatcherOptions):
    """Options of ``cvxpy``: the site options plus the cvxpy LP solver.

    Attributes
    ----------
    solver : str or None, default None
        cvxpy solver name (``None``: the first installed of HIGHS, CLARABEL, SCIPY, …).
    """

    solver: str | None = None


def _solve(problem: MatchingProblem, method: str, lp_backend: Any | None) -> Matching:
    from polarinterp.pipeline.matching import solve_signed_transport

    problem.validate()
    C = np.asarray(problem.cost, dtype=float)
    q0 = np.asarray(problem.sources.index, dtype=np.int64)
    q1 = np.asarray(problem.targets.index, dtype=np.int64)
    plan, status, solver, gap = solve_signed_transport(
        C,
        q0,
        q1,
        method=method,
        lp_backend=lp_backend,  # type: ignore[arg-type]
    )
    plan = np.asarray(plan, dtype=np.int64).reshape(C.shape)
    return Matching(
        plan=plan,
        objective=float((C * np.abs(plan)).sum()),
        status=str(status),
        solver=str(solver),
        max_fractionality=float(gap),
    )


class LPMatcher(Matcher):
    """Signed OT as the LP (5), solved by an ``lp`` backend (HiGHS dual simplex default)."""

    name: ClassVar[str] = "lp"
    Options: ClassVar[type[BaseModel]] = MatcherOptions
    backend_kind: ClassVar[str | None] = "lp"
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact", "integral"})

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) (see :class:`Matcher`)."""
        return _solve(problem, "lp", self.backends.get("lp"))


class MILPMatcher(Matcher):
    """Signed OT with every variable integral (the paper's MOSEK integer flag)."""

    name: ClassVar[str] = "milp"
    Options: ClassVar[type[BaseModel]] = MatcherOptions
    backend_kind: ClassVar[str | None] = "lp"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"milp"})
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "exact", "integral"})

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) by branch-and-cut."""
        return _solve(problem, "milp", self.backends.get("lp"))


class CvxpyMatcher(Matcher):
    """Signed OT through cvxpy (rounded to an integral optimum if the LP's is not)."""

    name: ClassVar[str] = "cvxpy"
    Options: ClassVar[type[BaseModel]] = CvxpyMatcherOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"integral"})
    requires: ClassVar[tuple[str, ...]] = ("cvxpy",)
    extra: ClassVar[str | None] = "cvxpy"

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) through cvxpy."""
        from polarinterp.backends.lp_cvxpy import CvxpyLP

        backend = CvxpyLP(CvxpyLP.Options(solver=self.options.solver))  # type: ignore[attr-defined]
        return _solve(problem, "cvxpy", backend)


class FlowMatcher(Matcher):
    """Signed OT by successive shortest paths (min-cost flow; no solver dependency)."""

    name: ClassVar[str] = "flow"
    Options: ClassVar[type[BaseModel]] = MatcherOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact", "integral"})

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) by min-cost flow."""
        return _solve(problem, "flow", None)
