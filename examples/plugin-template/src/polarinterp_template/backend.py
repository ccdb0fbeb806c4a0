r"""``scipy-linprog``: an lp backend on :func:`scipy.optimize.linprog` (HiGHS inside).

Solves :math:`\min c^\top x` s.t. :math:`A_{eq}x = b_{eq}`, :math:`A_{ub}x \le b_{ub}`,
:math:`\ell \le x \le u` (continuous only: no ``"milp"`` capability, so
polarinterp refuses integer problems for it).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.lp import LinearProgram, LPProblem, LPResult
from polarinterp.status import SolveStatus

__all__ = ["ScipyLinprog"]

# scipy.optimize.linprog status codes → polarinterp's status vocabulary.
_STATUS = {
    0: SolveStatus.OPTIMAL,
    1: SolveStatus.ITERATION_LIMIT,
    2: SolveStatus.INFEASIBLE,
    3: SolveStatus.UNBOUNDED,
    4: SolveStatus.ERROR,
}


class ScipyLinprogOptions(BaseModel):
    """Options of ``scipy-linprog`` (unknown keys are an error)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    method: Literal["highs", "highs-ds", "highs-ipm"] = "highs-ds"
    time_limit: float | None = Field(default=None, gt=0)


class ScipyLinprog(LinearProgram):
    """scipy.optimize.linprog (dual simplex by default)."""

    name: ClassVar[str] = "scipy-linprog"
    capabilities: ClassVar[frozenset[str]] = frozenset({"lp"})
    requires: ClassVar[tuple[str, ...]] = ("scipy",)
    extra: ClassVar[str | None] = None
    Options: ClassVar[type[BaseModel]] = ScipyLinprogOptions

    def _solve(self, prob: LPProblem) -> LPResult:
        from scipy.optimize import linprog

        opts = {} if self.options.time_limit is None else {"time_limit": self.options.time_limit}
        res = linprog(
            prob.c,
            A_ub=prob.A_ub if prob.A_ub.shape[0] else None,
            b_ub=prob.b_ub if prob.b_ub.size else None,
            A_eq=prob.A_eq if prob.A_eq.shape[0] else None,
            b_eq=prob.b_eq if prob.b_eq.size else None,
            bounds=np.column_stack([prob.lb, prob.ub]),
            method=self.options.method,
            options=opts,
        )
        status = _STATUS.get(int(res.status), SolveStatus.ERROR)
        x = np.asarray(res.x, dtype=np.float64) if res.x is not None else None
        return LPResult(
            status=status,
            x=x,
            objective=float(res.fun) if x is not None else float("nan"),
            raw_status=f"{res.status}: {res.message}",
            solver=self.name,
            time=0.0,
        )
