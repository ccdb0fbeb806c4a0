r"""Matchers (§5): signed optimal transport between singularities, eq. (4)/(5).

.. math::

    \min_T \sum_{ij} D_{ij}^2 |T_{ij}| \quad\text{s.t.}\quad
    \sum_j T_{ij} = q^0_i,\;\; \sum_i T_{ij} = q^1_j,          \tag{4}

with :math:`T = R - S`, :math:`R, S \ge 0` the LP (5), whose constraint matrix is totally
unimodular: an integral optimum exists (Proposition 5.1). Every matcher here returns one
and reports how far the solver's raw answer was from integral (``max_fractionality``);
a non-vertex optimum (e.g. an interior point) is replaced by an integral optimum of the
same problem (min-cost flow).

============  ==========================================================================
``lp``        the LP (5) through an ``lp`` backend (default HiGHS dual simplex)
``milp``      every variable integral (the paper's MOSEK integer flag); a MILP backend
``cvxpy``     through cvxpy and its default LP solver
``flow``      successive shortest paths (min-cost flow; no solver dependency)
============  ==========================================================================

The site options (``loops``, ``zero_sites``) shape the problem itself: the runner reads
them when it builds the :class:`~polarinterp.stages.MatchingProblem`
(:func:`polarinterp.numerics.sites.matching_problem`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from polarinterp.errors import SolverError, TopologyError
from polarinterp.stages.matcher import INTEGRAL_TOL, Matcher, Matching, MatchingProblem

if TYPE_CHECKING:
    from polarinterp.backend_kinds.lp import LinearProgram

__all__ = [
    "CvxpyMatcher",
    "CvxpyMatcherOptions",
    "FlowMatcher",
    "LPMatcher",
    "MILPMatcher",
    "MatcherOptions",
    "min_cost_flow_transport",
    "solve_signed_transport",
]

#: ``solve(C, q0, q1) -> (plan, status, solver, max_fractionality)``.
_Solve = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, str, str, float]]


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


def solve_signed_transport(
    C: np.ndarray, q0: np.ndarray, q1: np.ndarray, lp: LinearProgram, *, integral: bool
) -> tuple[np.ndarray, str, str, float]:
    """Solve eq. (4) for a cost matrix through an LP backend.

    Parameters
    ----------
    C : ndarray, shape (m, n)
        Costs ``D²``, non-negative.
    q0 : ndarray of int, shape (m,)
    q1 : ndarray of int, shape (n,)
    lp : LinearProgram
        The backend (MILP-capable when ``integral``).
    integral : bool
        Declare every variable integral.

    Returns
    -------
    plan : ndarray of int64, shape (m, n)
    status : str
    solver : str
    max_fractionality : float
        ``max |T_raw − round(T_raw)|`` of the backend's raw answer.

    Raises
    ------
    SolverError
        Non-optimal solver status.
    """
    from polarinterp.backend_kinds.lp import signed_transport_lp as build_lp
    from polarinterp.status import require_optimal

    m, n = C.shape
    prob, _, _ = build_lp(C, q0, q1, integral=integral)
    res = lp.solve_problem(prob)
    require_optimal(res, "signed OT matching (§5)")
    x = np.asarray(res.x)
    raw = x[: m * n].reshape(m, n) - x[m * n :].reshape(m, n)
    plan = np.rint(raw).astype(np.int64)
    gap = float(np.abs(raw - plan).max(initial=0.0))
    if gap > INTEGRAL_TOL or np.any(plan.sum(axis=1) != q0) or np.any(plan.sum(axis=0) != q1):
        # a non-vertex optimum (e.g. interior point): fall back to an integral vertex of
        # the same problem so the plan is usable; the gap stays reported
        plan = min_cost_flow_transport(C, q0, q1)
    return plan, str(res.status), str(res.solver), gap


def _matching(problem: MatchingProblem, solve: _Solve) -> Matching:
    """Validate, solve with ``solve(C, q0, q1) -> (plan, status, solver, gap)``, report."""
    problem.validate()
    C = np.asarray(problem.cost, dtype=float)
    q0 = np.asarray(problem.sources.index, dtype=np.int64)
    q1 = np.asarray(problem.targets.index, dtype=np.int64)
    if C.size == 0 and not q0.size and not q1.size:
        plan, status, solver, gap = np.zeros(C.shape, dtype=np.int64), "optimal", "none", 0.0
    else:
        plan, status, solver, gap = solve(C, q0, q1)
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
    options: MatcherOptions
    backend_kind: ClassVar[str | None] = "lp"
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact", "integral"})

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) (see :class:`~polarinterp.stages.Matcher`)."""
        lp = self._lp()
        return _matching(
            problem, lambda C, q0, q1: solve_signed_transport(C, q0, q1, lp, integral=False)
        )

    def _lp(self) -> LinearProgram:
        lp = self.backends.get("lp")
        if lp is None:  # built outside a config: the default simplex
            from polarinterp.backends.lp_highs import HighsSimplex

            lp = HighsSimplex()
        return lp


class MILPMatcher(LPMatcher):
    """Signed OT with every variable integral (the paper's MOSEK integer flag)."""

    name: ClassVar[str] = "milp"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"milp"})
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "exact", "integral"})

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) by branch-and-cut."""
        lp = self._lp()
        return _matching(
            problem, lambda C, q0, q1: solve_signed_transport(C, q0, q1, lp, integral=True)
        )

    def _lp(self) -> LinearProgram:
        lp = self.backends.get("lp")
        if lp is None:
            from polarinterp.backends.lp_highs import HighsMILP

            lp = HighsMILP()
        return lp


class CvxpyMatcher(Matcher):
    """Signed OT through cvxpy (rounded to an integral optimum if the LP's is not)."""

    name: ClassVar[str] = "cvxpy"
    Options: ClassVar[type[BaseModel]] = CvxpyMatcherOptions
    options: CvxpyMatcherOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"integral"})
    requires: ClassVar[tuple[str, ...]] = ("cvxpy",)
    extra: ClassVar[str | None] = "cvxpy"

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) through cvxpy."""
        from polarinterp.backends.lp_cvxpy import CvxpyLP

        lp = CvxpyLP(CvxpyLP.Options(solver=self.options.solver))
        return _matching(
            problem, lambda C, q0, q1: solve_signed_transport(C, q0, q1, lp, integral=False)
        )


class FlowMatcher(Matcher):
    """Signed OT by successive shortest paths (min-cost flow; no solver dependency)."""

    name: ClassVar[str] = "flow"
    Options: ClassVar[type[BaseModel]] = MatcherOptions
    options: MatcherOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact", "integral"})

    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4) by min-cost flow."""
        return _matching(
            problem,
            lambda C, q0, q1: (min_cost_flow_transport(C, q0, q1), "optimal", "ssp-flow", 0.0),
        )


def min_cost_flow_transport(C: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    r"""Integral optimum of eq. (4) by successive shortest paths.

    The signed problem is an uncapacitated min-cost flow on the complete bipartite
    graph with an arc ``i → j`` (increase :math:`T_{ij}`) and ``j → i`` (decrease it),
    both of cost :math:`C_{ij} \ge 0`; node ``i`` supplies :math:`q^0_i`, node ``j``
    demands :math:`q^1_j`. In the residual graph moving :math:`T_{ij}` toward 0 costs
    :math:`-C_{ij}` (capacity :math:`|T_{ij}|`). Each augmentation sends an integer
    amount along a Bellman–Ford shortest path from a node with excess to the nearest
    node with deficit; no negative cycle arises (SSP invariant).

    Parameters
    ----------
    C : (m, n) float, non-negative
    q0 : (m,) int
    q1 : (n,) int, ``Σ q1 = Σ q0``

    Returns
    -------
    (m, n) int64
    """
    m, n = C.shape
    T = np.zeros((m, n), dtype=np.int64)
    q0 = np.asarray(q0, dtype=np.int64)
    q1 = np.asarray(q1, dtype=np.int64)
    if q0.sum() != q1.sum():
        raise TopologyError(f"signed transport: supplies sum to {q0.sum()}, demands to {q1.sum()}")
    N = m + n
    for _ in range(int(np.abs(q0).sum() + np.abs(q1).sum()) + 1):
        excess = np.concatenate([q0 - T.sum(axis=1), T.sum(axis=0) - q1])
        if not excess.any():
            return T
        s = int(np.flatnonzero(excess > 0)[0])
        # residual arc weights W[u, v]; sources 0..m-1, targets m..m+n-1
        W = np.full((N, N), np.inf)
        W[:m, m:] = np.where(T < 0, -C, C)  # i -> j: increase T_ij
        W[m:, :m] = np.where(T > 0, -C, C).T  # j -> i: decrease T_ij
        dist = np.full(N, np.inf)
        pred = np.full(N, -1)
        dist[s] = 0.0
        for _it in range(N):
            cand = dist[:, None] + W
            u = np.argmin(cand, axis=0)
            best = cand[u, np.arange(N)]
            thresh = np.full(N, np.inf)
            fin = np.isfinite(dist)
            thresh[fin] = dist[fin] - 1e-12 * (1.0 + np.abs(dist[fin]))
            better = best < thresh
            if not better.any():
                break
            dist[better] = best[better]
            pred[better] = u[better]
        else:
            raise SolverError("signed transport (flow): negative cycle in the residual graph")
        deficit = np.flatnonzero((excess < 0) & np.isfinite(dist))
        t = int(deficit[np.argmin(dist[deficit])])
        path = [t]
        while path[-1] != s:
            path.append(int(pred[path[-1]]))
        path.reverse()
        amount = min(int(excess[s]), int(-excess[t]))
        for u, v in itertools.pairwise(path):
            if u < m:  # i -> j
                i, j = u, v - m
                if T[i, j] < 0:
                    amount = min(amount, int(-T[i, j]))
            else:  # j -> i
                i, j = v, u - m
                if T[i, j] > 0:
                    amount = min(amount, int(T[i, j]))
        for u, v in itertools.pairwise(path):
            if u < m:
                T[u, v - m] += amount
            else:
                T[v, u - m] -= amount
    raise SolverError("signed transport (flow): did not converge")
