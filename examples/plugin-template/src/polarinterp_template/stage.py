r"""``template-transport``: a Matcher (§5) on any lp backend.

Builds the LP (5) with :func:`polarinterp.backend_kinds.lp.signed_transport_lp`, solves it
with the configured backend, requires an optimal status, and rounds the plan — which
is integral at a vertex solution by Proposition 5.1 (total unimodularity); a plan
further than ``integrality_tolerance`` from integers is an error, never used.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.lp import signed_transport_lp
from polarinterp.errors import SolverError
from polarinterp.stages import Matcher, Matching, MatchingProblem
from polarinterp.status import require_optimal

__all__ = ["TransportMatcher"]


class TransportMatcherOptions(BaseModel):
    """Options of ``template-transport``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    integral: bool = False
    integrality_tolerance: float = Field(default=1e-6, gt=0, lt=0.5)


class TransportMatcher(Matcher):
    """Signed optimal transport (eq. 4/5) on the configured lp backend."""

    name: ClassVar[str] = "template-transport"
    Options: ClassVar[type[BaseModel]] = TransportMatcherOptions
    backend_kind: ClassVar[str | None] = "lp"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"lp"})

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4); see :meth:`polarinterp.stages.Matcher.match`."""
        problem.validate()
        lp, m, n = signed_transport_lp(
            problem.cost, problem.sources.index, problem.targets.index,
            integral=self.options.integral,
        )
        res = require_optimal(self.backend("lp").solve_problem(lp), "signed OT matching")
        x = np.asarray(res.x)
        raw = x[: m * n].reshape(m, n) - x[m * n :].reshape(m, n)
        plan = np.rint(raw).astype(np.int64)
        frac = float(np.abs(raw - plan).max()) if raw.size else 0.0
        if frac > self.options.integrality_tolerance:
            raise SolverError(
                f"matcher '{self.name}': lp backend '{res.solver}' returned a fractional "
                f"plan (max distance to an integer {frac:.2g}); use a simplex or MILP backend"
            )
        cost = np.asarray(problem.cost, dtype=np.float64)
        return Matching(
            plan=plan,
            objective=float((cost * np.abs(plan)).sum()),
            status=str(res.status),
            solver=res.solver,
            max_fractionality=frac,
        )
