r"""The synchronisation SDP (eq. 9) solved by cvxpy with SCS (default) or Clarabel.

Solves, over a complex Hermitian variable (see :mod:`polarinterp.backend_kinds.sdp`),

.. math::

    \max \operatorname{Re}\operatorname{tr}(C X) \quad\text{s.t.}\quad
    Y = \begin{pmatrix} 1 & z^* \\ z & X \end{pmatrix} \succeq 0,\;\;
    \operatorname{diag} Y = 1,\;\; z_i = a_i\ (i \in P),

with the border only when nodes are fixed (else :math:`X \succeq 0`,
:math:`X_{ii}=1`). Statuses are reported as cvxpy gives them: SCS often ends at
``optimal`` for moderate ``eps``; Clarabel was measured to stall at
``optimal_inaccurate`` on 51×51 complex problems — that status is kept, never
upgraded.

A solver stopped by a limit is reported as that limit, not as cvxpy's summary: SCS
returns ``optimal_inaccurate`` when it reaches ``max_iters`` or ``time_limit`` (its own
status says which: ``solved (inaccurate - reached max_iters)``), Clarabel ``user_limit``
for both; they map to ``iteration_limit`` / ``time_limit`` (:func:`_limit_status`), with
the solver's own words in ``raw_status``.
"""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.sdp import (
    SDPResult,
    SemidefiniteProgram,
    SyncProblem,
    round_solution,
)
from polarinterp.errors import BackendUnavailableError, SolverError
from polarinterp.status import SolveStatus, from_cvxpy

__all__ = ["SCSSDP", "ClarabelSDP", "CvxpySDP"]


class CvxpySDPOptions(BaseModel):
    """Options of the cvxpy SDP backends.

    Attributes
    ----------
    solver : str
        cvxpy solver name (``"SCS"``, ``"CLARABEL"``, ``"MOSEK"``, …); fixed for
        ``"scs"`` / ``"clarabel"``.
    eps : float
        Convergence tolerance (SCS ``eps_abs``/``eps_rel``; Clarabel gap and feasibility).
    max_iters : int
        Iteration limit.
    time_limit : float or None
        Seconds (SCS ``time_limit_secs``, Clarabel ``time_limit``).
    solver_options : dict
        Extra keyword arguments for ``Problem.solve`` (override the above).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    solver: str = "SCS"
    eps: float = Field(1e-5, gt=0)
    max_iters: int = Field(100000, ge=1, le=2**31 - 1)  # the solvers' C int
    time_limit: float | None = Field(None, gt=0)
    solver_options: dict[str, Any] = Field(default_factory=dict)


class SCSOptions(CvxpySDPOptions):
    """Options of :class:`SCSSDP` (``solver`` must stay ``"SCS"``)."""

    solver: str = Field("SCS", pattern="^SCS$")


class ClarabelOptions(CvxpySDPOptions):
    """Options of :class:`ClarabelSDP` (``solver`` must stay ``"CLARABEL"``)."""

    solver: str = Field("CLARABEL", pattern="^CLARABEL$")
    eps: float = Field(1e-8, gt=0)
    max_iters: int = Field(200, ge=1, le=2**31 - 1)


def _limit_status(
    solver: str, problem: Any, o: CvxpySDPOptions, status: SolveStatus
) -> tuple[SolveStatus, str]:
    """Refine cvxpy's status with the solver's own report; returns (status, raw_status)."""
    raw = str(problem.status)
    stats = problem.solver_stats
    if solver == "SCS":
        extra = getattr(stats, "extra_stats", None)
        info = extra.get("info", {}) if isinstance(extra, dict) else {}
        own = str(info.get("status", "")) if isinstance(info, dict) else ""
        if own:
            raw = f"{raw} ({own})"
        if "max_iters" in own:
            return SolveStatus.ITERATION_LIMIT, raw
        if "time_limit" in own:
            return SolveStatus.TIME_LIMIT, raw
    elif solver == "CLARABEL" and raw == "user_limit":
        iters = getattr(stats, "num_iters", None)
        if iters is not None and iters >= o.max_iters:
            return SolveStatus.ITERATION_LIMIT, f"{raw} (max_iter {o.max_iters} reached)"
        if o.time_limit is not None:
            return SolveStatus.TIME_LIMIT, f"{raw} (time_limit {o.time_limit:g} s reached)"
    return status, raw


def _solver_kwargs(solver: str, o: CvxpySDPOptions) -> dict[str, Any]:
    if solver == "SCS":
        kw: dict[str, Any] = {"eps_abs": o.eps, "eps_rel": o.eps, "max_iters": o.max_iters}
        if o.time_limit is not None:
            kw["time_limit_secs"] = o.time_limit
    elif solver == "CLARABEL":
        kw = {
            "tol_gap_abs": o.eps,
            "tol_gap_rel": o.eps,
            "tol_feas": o.eps,
            "max_iter": o.max_iters,
        }
        if o.time_limit is not None:
            kw["time_limit"] = o.time_limit
    else:
        kw = {}
    kw.update(o.solver_options)
    return kw


class CvxpySDP(SemidefiniteProgram):
    """The eq. 9 relaxation through cvxpy with any installed SDP solver (default SCS).

    Capabilities: ``complex_hermitian``, ``fixed``, ``relaxation``.
    """

    name: ClassVar[str] = "cvxpy"
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {"complex_hermitian", "fixed", "relaxation"}
    )
    requires: ClassVar[tuple[str, ...]] = ("cvxpy", "scs")
    extra: ClassVar[str | None] = "cvxpy"
    Options: ClassVar[type[BaseModel]] = CvxpySDPOptions
    options: CvxpySDPOptions

    def _solve(self, prob: SyncProblem) -> SDPResult:
        cp = self._import("cvxpy")
        solver = self.options.solver.upper()
        if solver not in cp.installed_solvers():
            raise BackendUnavailableError(
                f"sdp backend '{self.name}': cvxpy solver {solver!r} is not installed "
                f"(installed: {', '.join(cp.installed_solvers())})"
            )
        m = prob.m
        bordered = prob.fixed_index.size > 0
        size = m + 1 if bordered else m
        off = 1 if bordered else 0
        Caug = np.zeros((size, size), dtype=np.complex128)
        Caug[off:, off:] = prob.C
        Y = cp.Variable((size, size), hermitian=True)
        cons = [Y >> 0, cp.real(cp.diag(Y)) == 1]
        if bordered:
            cons.append(Y[prob.fixed_index + 1, 0] == prob.fixed_value)
        problem = cp.Problem(cp.Maximize(cp.real(cp.trace(Caug @ Y))), cons)
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": reported as status optimal_inaccurate
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                problem.solve(solver=solver, **_solver_kwargs(solver, self.options))
        except cp.error.SolverError as err:
            return SDPResult(
                status=SolveStatus.ERROR,
                X=None,
                objective=float("nan"),
                raw_status=f"solver_error: {err}",
                rounded=None,
                solver=f"{self.name}:{solver}",
            )
        except (TypeError, ValueError) as err:
            raise SolverError(f"sdp backend '{self.name}' ({solver}): {err}") from err
        status, raw = _limit_status(
            solver, problem, self.options, from_cvxpy(problem.status)
        )
        if Y.value is None:
            return SDPResult(
                status=status if status is not SolveStatus.OPTIMAL else SolveStatus.ERROR,
                X=None,
                objective=float("nan"),
                raw_status=raw,
                rounded=None,
                solver=f"{self.name}:{solver}",
            )
        Yv = np.asarray(Y.value, dtype=np.complex128)
        X = Yv[off:, off:]
        return SDPResult(
            status=status,
            X=X,
            objective=float(np.real(np.trace(prob.C @ X))),
            raw_status=raw,
            rounded=round_solution(prob, Yv, bordered),
            solver=f"{self.name}:{solver}",
        )


class SCSSDP(CvxpySDP):
    """The eq. 9 relaxation with SCS (first-order; measured 0.5–0.8 s for 51×51 complex).

    Capabilities: ``complex_hermitian``, ``fixed``, ``relaxation``.
    """

    name: ClassVar[str] = "scs"
    requires: ClassVar[tuple[str, ...]] = ("cvxpy", "scs")
    extra: ClassVar[str | None] = "scs"
    Options: ClassVar[type[BaseModel]] = SCSOptions


class ClarabelSDP(CvxpySDP):
    """The eq. 9 relaxation with Clarabel (interior point; may end ``optimal_inaccurate``).

    Capabilities: ``complex_hermitian``, ``fixed``, ``relaxation``.
    """

    name: ClassVar[str] = "clarabel"
    requires: ClassVar[tuple[str, ...]] = ("cvxpy", "clarabel")
    extra: ClassVar[str | None] = "clarabel"
    Options: ClassVar[type[BaseModel]] = ClarabelOptions
