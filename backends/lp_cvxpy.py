r"""(MI)LP through cvxpy with any installed LP solver (``cvxpy.installed_solvers()``).

Solves the problem of :mod:`polarinterp.backend_kinds.lp`,
:math:`\min c^\top x` s.t. :math:`A_{eq}x=b_{eq}`, :math:`A_{ub}x\le b_{ub}`,
:math:`\ell\le x\le u`, as a cvxpy ``Problem``. Integrality is supported when the
chosen solver is MIP-capable (HIGHS, GLPK_MI, CBC, SCIP, GUROBI, …); with any
other solver asking for integrality raises :class:`~polarinterp.errors.PluginError`.
The backend declares ``"milp"`` because its default solver (HIGHS) is MIP-capable.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.lp import LinearProgram, LPProblem, LPResult
from polarinterp.errors import BackendUnavailableError, PluginError, SolverError
from polarinterp.status import SolveStatus, from_cvxpy

__all__ = ["CvxpyLP"]

#: cvxpy solvers that accept integer variables in an LP.
MIP_SOLVERS = frozenset(
    {"HIGHS", "GLPK_MI", "CBC", "SCIP", "GUROBI", "CPLEX", "MOSEK", "XPRESS", "COPT", "SCIPY"}
)
#: Preference order when ``solver`` is ``None``.
DEFAULT_ORDER = ("HIGHS", "CLARABEL", "SCIPY", "GLPK", "ECOS", "SCS")


class CvxpyLPOptions(BaseModel):
    """Options of :class:`CvxpyLP`.

    Attributes
    ----------
    solver : str or None
        A cvxpy solver name (``"HIGHS"``, ``"CLARABEL"``, ``"SCIPY"``, ``"GLPK"``, …);
        ``None`` picks the first installed of HIGHS, CLARABEL, SCIPY, GLPK, ECOS, SCS.
    solver_options : dict
        Extra keyword arguments for ``Problem.solve``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    solver: str | None = Field(None, min_length=1)
    solver_options: dict[str, Any] = Field(default_factory=dict)


class CvxpyLP(LinearProgram):
    """cvxpy front end to any installed LP (or MILP) solver; default solver HIGHS.

    Capabilities: ``lp``, ``milp`` (with a MIP-capable solver only).
    """

    name: ClassVar[str] = "cvxpy"
    capabilities: ClassVar[frozenset[str]] = frozenset({"lp", "milp"})
    requires: ClassVar[tuple[str, ...]] = ("cvxpy",)
    extra: ClassVar[str | None] = "cvxpy"
    Options: ClassVar[type[BaseModel]] = CvxpyLPOptions
    options: CvxpyLPOptions

    def solver_name(self) -> str:
        """The cvxpy solver this instance uses (checked against ``installed_solvers()``)."""
        cp = self._import("cvxpy")
        installed = set(cp.installed_solvers())
        if self.options.solver is not None:
            want = self.options.solver.upper()
            if want not in installed:
                raise BackendUnavailableError(
                    f"lp backend '{self.name}': cvxpy solver {want!r} is not installed; "
                    f"installed: {', '.join(sorted(installed))}"
                )
            return want
        for s in DEFAULT_ORDER:
            if s in installed:
                return s
        raise BackendUnavailableError(
            f"lp backend '{self.name}': no LP solver installed for cvxpy "
            f"(installed: {', '.join(sorted(installed)) or 'none'}); pip install highspy"
        )

    def _solve(self, prob: LPProblem) -> LPResult:
        cp = self._import("cvxpy")
        solver = self.solver_name()
        if prob.is_mip and solver not in MIP_SOLVERS:
            raise PluginError(
                f"lp backend '{self.name}': cvxpy solver {solver} cannot solve "
                f"mixed-integer problems; choose one of {', '.join(sorted(MIP_SOLVERS))}"
            )
        n = prob.n
        integ = prob.integrality if prob.is_mip else None
        all_int = integ is not None and bool(integ.all())
        x = cp.Variable(n, integer=True) if all_int else cp.Variable(n)
        cons = []
        if integ is not None and not all_int:
            # mixed problem: an integer copy of the integral coordinates
            idx = np.flatnonzero(integ)
            z = cp.Variable(idx.size, integer=True)
            cons.append(x[idx] == z)
        if prob.A_eq.shape[0]:
            cons.append(prob.A_eq @ x == prob.b_eq)
        if prob.A_ub.shape[0]:
            cons.append(prob.A_ub @ x <= prob.b_ub)
        fin_lb = np.isfinite(prob.lb)
        fin_ub = np.isfinite(prob.ub)
        if fin_lb.any():
            cons.append(x[np.flatnonzero(fin_lb)] >= prob.lb[fin_lb])
        if fin_ub.any():
            cons.append(x[np.flatnonzero(fin_ub)] <= prob.ub[fin_ub])
        problem = cp.Problem(cp.Minimize(prob.c @ x), cons)
        if solver == "HIGHS":
            from polarinterp.backends.lp_highs import _new_highs

            _new_highs(self._import("highspy"))  # absorbs HiGHS's one-time banner
        try:
            problem.solve(solver=solver, **self.options.solver_options)
        except cp.error.SolverError as err:
            return LPResult(
                status=SolveStatus.ERROR,
                x=None,
                objective=float("nan"),
                raw_status=f"solver_error: {err}",
                solver=f"{self.name}:{solver}",
                time=0.0,
            )
        except (TypeError, ValueError) as err:
            raise SolverError(f"lp backend '{self.name}' ({solver}): {err}") from err
        status = from_cvxpy(problem.status)
        xv = None if x.value is None else np.asarray(x.value, dtype=np.float64).ravel()
        obj = float(prob.c @ xv) if xv is not None else float("nan")
        return LPResult(
            status=status,
            x=xv if status is not SolveStatus.INFEASIBLE else None,
            objective=obj,
            raw_status=str(problem.status),
            solver=f"{self.name}:{solver}",
            time=0.0,
        )
