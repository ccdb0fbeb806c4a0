"""One status vocabulary for every numerical solver result.

Every backend maps its solver's raw status (a HiGHS ``HighsModelStatus``, a cvxpy
status string, a scipy / pyamg ``info`` code) to a :class:`SolveStatus` with one of
the mapping functions below, and keeps the raw status as a string beside it. A
caller that needs a solution calls :func:`require_optimal`, so a non-optimal status
is never used silently.
"""

from __future__ import annotations

from enum import Enum
from typing import Any, Protocol

from polarinterp.errors import SolverError

__all__ = [
    "CERTIFICATE_RTOL",
    "LIMITED",
    "RESULT_STATUSES",
    "SolveStatus",
    "check_relaxation",
    "from_cvxpy",
    "from_highs",
    "from_iterative_info",
    "require_optimal",
]


class SolveStatus(str, Enum):
    """Outcome of a numerical solve, shared by every backend kind and stage result.

    Attributes
    ----------
    OPTIMAL
        A proven optimum (to the solver's tolerances).
    OPTIMAL_INACCURATE
        The solver believes it is optimal but could not reach its tolerances.
    FEASIBLE
        Every constraint holds, optimality is not proven: a heuristic's answer, a
        relaxation's rounding without a certificate, or a solve stopped at a limit whose
        point was checked feasible.
    INFEASIBLE, UNBOUNDED
        Proven.
    ITERATION_LIMIT, TIME_LIMIT
        Stopped at a limit without a usable (feasible) point.
    ERROR
        Anything else (never guessed).
    """

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    ITERATION_LIMIT = "iteration_limit"
    TIME_LIMIT = "time_limit"
    ERROR = "error"

    def __str__(self) -> str:  # "optimal", not "SolveStatus.OPTIMAL"
        return self.value


#: The statuses a stage result may carry (a stage that cannot produce a usable answer
#: raises :class:`~polarinterp.errors.SolverError` instead of returning one).
RESULT_STATUSES: frozenset[str] = frozenset(
    {SolveStatus.OPTIMAL.value, SolveStatus.OPTIMAL_INACCURATE.value, SolveStatus.FEASIBLE.value}
)


class _HasStatus(Protocol):
    status: SolveStatus
    raw_status: str
    solver: str


# HiGHS ``HighsModelStatus`` member names (``str(status)`` is "HighsModelStatus.kOptimal").
_HIGHS: dict[str, SolveStatus] = {
    "kOptimal": SolveStatus.OPTIMAL,
    "kInfeasible": SolveStatus.INFEASIBLE,
    "kUnbounded": SolveStatus.UNBOUNDED,
    # Backends re-run without presolve to tell these two apart; if it persists it
    # is reported as an error, never guessed.
    "kUnboundedOrInfeasible": SolveStatus.ERROR,
    "kIterationLimit": SolveStatus.ITERATION_LIMIT,
    "kTimeLimit": SolveStatus.TIME_LIMIT,
    "kSolutionLimit": SolveStatus.ITERATION_LIMIT,
    "kInterrupt": SolveStatus.TIME_LIMIT,
    "kHighsInterrupt": SolveStatus.TIME_LIMIT,
    "kObjectiveBound": SolveStatus.ERROR,
    "kObjectiveTarget": SolveStatus.ERROR,
    "kMemoryLimit": SolveStatus.ERROR,
    "kModelEmpty": SolveStatus.OPTIMAL,
}


def highs_status_name(raw: Any) -> str:
    """Name of a HiGHS model status, e.g. ``"kOptimal"``."""
    name = getattr(raw, "name", None)
    if isinstance(name, str):
        return name
    return str(raw).rsplit(".", 1)[-1]


def from_highs(raw: Any) -> SolveStatus:
    """Map a ``highspy.HighsModelStatus`` (or its name) to a :class:`SolveStatus`.

    Unknown, not-set and error statuses (load, presolve, solve, postsolve errors)
    map to :attr:`SolveStatus.ERROR`.
    """
    return _HIGHS.get(highs_status_name(raw), SolveStatus.ERROR)


_CVXPY: dict[str, SolveStatus] = {
    "optimal": SolveStatus.OPTIMAL,
    "optimal_inaccurate": SolveStatus.OPTIMAL_INACCURATE,
    "infeasible": SolveStatus.INFEASIBLE,
    "infeasible_inaccurate": SolveStatus.INFEASIBLE,
    "unbounded": SolveStatus.UNBOUNDED,
    "unbounded_inaccurate": SolveStatus.UNBOUNDED,
    # cvxpy folds iteration and time limits into "user_limit"; the cvxpy backends read
    # the solver's own report to tell them apart
    "user_limit": SolveStatus.ITERATION_LIMIT,
    # "infeasible_or_unbounded" is deliberately an error: we do not guess which.
    "infeasible_or_unbounded": SolveStatus.ERROR,
    "solver_error": SolveStatus.ERROR,
}


def from_cvxpy(raw: str | None) -> SolveStatus:
    """Map a cvxpy ``problem.status`` string to a :class:`SolveStatus`.

    ``infeasible_inaccurate`` / ``unbounded_inaccurate`` map to infeasible /
    unbounded (the raw string is kept by the caller); ``user_limit`` to
    iteration_limit; anything unknown (including ``None``) to error.
    """
    if raw is None:
        return SolveStatus.ERROR
    return _CVXPY.get(str(raw).lower(), SolveStatus.ERROR)


LIMITED = frozenset(
    {SolveStatus.OPTIMAL_INACCURATE, SolveStatus.ITERATION_LIMIT, SolveStatus.TIME_LIMIT}
)
"""Statuses that may carry a usable (but unproven) answer: inaccurate or stopped at a limit."""

CERTIFICATE_RTOL: float = 1e-4
"""A limited relaxation is still a certificate when its bound is within this relative
distance of the value of the rounded answer (measured: Clarabel's ``optimal_inaccurate``
on 30×30 chains is within 1.1e-7; SCS stopped by ``max_iters: 1`` is 5.6e2 off)."""


def check_relaxation(
    result: _HasStatus,
    *,
    bound: float,
    value: float,
    what: str,
    accept_inaccurate: bool = False,
) -> None:
    """Accept an optimal relaxation, or a limited one whose certificate still means something.

    A relaxation of a maximisation gives an upper ``bound`` on the value of any feasible
    answer; the rounded answer has ``value``. With an optimal status the pair is
    accepted as is (a gap means the relaxation is not tight, which is information).
    With a limited status (:data:`LIMITED`) the bound is not proven; it is accepted
    only when ``|bound − value| <= CERTIFICATE_RTOL · max(1, |value|)`` (the bound is
    then, up to that tolerance, attained by the rounded answer), or when
    ``accept_inaccurate`` says to use the rounded answer anyway. The caller reports the
    status (it reaches the user as a warning line and ``report.json``).

    Raises
    ------
    SolverError
        Any other status, a non-finite bound or value, or a limited status whose
        certificate is meaningless (the message gives the gap and the option to set).
    """
    status = result.status
    head = f"{what}: solver '{result.solver}' returned status '{status.value}' " \
        f"(raw status: {result.raw_status})"
    if status is SolveStatus.OPTIMAL:
        return
    if status not in LIMITED:
        raise SolverError(f"{head}; a non-optimal result is not used")
    if accept_inaccurate:
        return
    import math

    if not (math.isfinite(bound) and math.isfinite(value)):
        raise SolverError(f"{head} without a finite bound; the result is not used")
    gap = abs(bound - value)
    if gap > CERTIFICATE_RTOL * max(1.0, abs(value)):
        raise SolverError(
            f"{head} and its relaxation bound {bound:.6g} is {gap:.3g} away from the rounded "
            f"answer's value {value:.6g}: no certificate; raise the solver's limits, or set "
            "the stage option accept_inaccurate: true to use the rounded answer anyway"
        )


def from_iterative_info(info: int) -> SolveStatus:
    """Map a scipy / pyamg iterative ``info`` code to a :class:`SolveStatus`.

    ``0`` is convergence to the requested tolerance, ``> 0`` the iteration count
    reached without convergence, ``< 0`` a breakdown or illegal input.
    """
    if info == 0:
        return SolveStatus.OPTIMAL
    if info > 0:
        return SolveStatus.ITERATION_LIMIT
    return SolveStatus.ERROR


def require_optimal(
    result: _HasStatus,
    what: str,
    *,
    allow_inaccurate: bool = False,
    allow_feasible: bool = False,
) -> _HasStatus:
    """Return ``result`` if it is optimal, else raise :class:`SolverError`.

    Parameters
    ----------
    result : object with ``status``, ``raw_status`` and ``solver`` attributes
        An :class:`~polarinterp.backend_kinds.lp.LPResult`,
        :class:`~polarinterp.backend_kinds.sdp.SDPResult` or
        :class:`~polarinterp.backend_kinds.poisson.PoissonInfo`.
    what : str
        What was being solved, for the message (e.g. ``"signed OT matching, frame 3"``).
    allow_inaccurate : bool, default False
        Also accept :attr:`SolveStatus.OPTIMAL_INACCURATE`.
    allow_feasible : bool, default False
        Also accept :attr:`SolveStatus.FEASIBLE` (a caller content with a feasible point,
        e.g. a heuristic stage under a time limit).

    Raises
    ------
    SolverError
        Naming the solver, the mapped and raw status, and ``what``.
    """
    ok = {SolveStatus.OPTIMAL}
    if allow_inaccurate:
        ok.add(SolveStatus.OPTIMAL_INACCURATE)
    if allow_feasible:
        ok.add(SolveStatus.FEASIBLE)
    if result.status not in ok:
        raise SolverError(
            f"{what}: solver '{result.solver}' returned status '{result.status.value}' "
            f"(raw status: {result.raw_status}); a non-optimal result is not used"
        )
    return result
