r"""Singularity matching by signed optimal transport (§5, eq. 4/5).

Sources are the singular interior vertices of keyframe 0 and the boundary loops,
targets the same for keyframe 1; :math:`q^0, q^1` are their integer index numerators
(the index is :math:`q/N`). The plan :math:`T` solves

.. math::

    \min_T \sum_{ij} D_{ij}^2 |T_{ij}| \quad\text{s.t.}\quad
    \sum_j T_{ij} = q^0_i,\;\; \sum_i T_{ij} = q^1_j,          \tag{4}

with :math:`D_{ij}` the geodesic distance (to a loop: to its nearest vertex; a loop to
itself: 0). The constraint matrix is totally unimodular, so an integral optimum exists
(Proposition 5.1); every method here returns one and reports how far the solver's raw
answer was from integral.

Methods
-------
``"lp"``
    HiGHS dual simplex on the LP (5) (vertex solutions are integral).
``"milp"``
    HiGHS branch-and-cut with every variable integral (the paper's MOSEK choice).
``"cvxpy"``
    cvxpy with its default LP solver (an interior point method may return a
    non-vertex optimum when the optimum is not unique; it is then rounded and the
    deviation reported).
``"flow"``
    Successive shortest paths on the bipartite residual graph (no solver dependency);
    integral by construction.

Loops: by default *every* boundary loop is a site on both sides (a loop whose index is
0 at both keyframes can still absorb index and re-emit it, which is how a singularity
crosses a hole, Fig. 12). ``loops="nonzero"`` keeps only loops with a nonzero index,
as the paper's text literally says.

Pair creation and annihilation: eq. (4) is infeasible when one side has no site at all
but the other has (a torus keyframe without singularities against one with a ±1 pair).
``zero_sites="auto"`` (default) then adds the other side's vertices as sites of index 0,
so a pair is created at (or annihilates into) a singularity's location at the cost of
moving one partner; ``"always"`` adds them in every case, ``"never"`` keeps eq. (4)
literally (and raises :class:`~polarinterp.errors.TopologyError` when it is infeasible).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from polarinterp.errors import InputError, SolverError, TopologyError
from polarinterp.field.matching import Indices
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.geodesics import GeodesicOracle, Site, SiteGeodesics

__all__ = [
    "Matching",
    "match_indices",
    "matching_sites",
    "min_cost_flow_transport",
    "solve_signed_transport",
]

MatchMethod = Literal["lp", "milp", "cvxpy", "flow"]

#: Largest distance of a plan entry from an integer that still counts as integral.
INTEGRAL_TOL = 1e-6


@dataclass
class Matching:
    """Result of the singularity matching.

    Attributes
    ----------
    sources : list of ("vertex", v) / ("loop", b)
        Sites of keyframe 0, length m.
    targets : list of ("vertex", v) / ("loop", b)
        Sites of keyframe 1, length n.
    q0 : (m,) int64
    q1 : (n,) int64
    plan : (m, n) int64
        Integral transport plan ``T`` (row sums ``q0``, column sums ``q1``).
    cost : (m, n) float
        ``D²``.
    objective : float
        ``Σ D²_ij |T_ij|``.
    status : str
        Solver status (``"optimal"``).
    solver : str
    integrality_gap : float
        ``max |T_raw − round(T_raw)|`` of the solver's raw answer (0 for ``"flow"``).
    integral : bool
        ``integrality_gap <= INTEGRAL_TOL``.
    time : float
        Wall time (seconds), geodesics included.
    """

    sources: list[Site]
    targets: list[Site]
    q0: np.ndarray
    q1: np.ndarray
    plan: np.ndarray
    cost: np.ndarray
    objective: float
    status: str
    solver: str
    integrality_gap: float
    integral: bool
    time: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def transfers(self) -> list[tuple[Site, Site, int]]:
        """Nonzero entries ``(source, target, T_ij)`` in row-major order."""
        i, j = np.nonzero(self.plan)
        return [
            (self.sources[a], self.targets[b], int(self.plan[a, b]))
            for a, b in zip(i, j, strict=True)
        ]

    def to_dict(self) -> list[dict[str, Any]]:
        """``[{"from": …, "to": …, "amount": …}]`` (the ``singularities.json`` contract)."""

        def name(s: Site) -> dict[str, int]:
            return {s[0]: int(s[1])}

        return [{"from": name(a), "to": name(b), "amount": t} for a, b, t in self.transfers()]


def _sites(mesh: TriMesh, idx: Indices, loops: str) -> tuple[list[Site], np.ndarray]:
    sites: list[Site] = [("vertex", int(v)) for v in np.flatnonzero(idx.vertex)]
    q = [int(idx.vertex[v]) for v in np.flatnonzero(idx.vertex)]
    for b in range(mesh.n_boundary_loops):
        if loops == "all" or idx.boundary[b] != 0:
            sites.append(("loop", b))
            q.append(int(idx.boundary[b]))
    return sites, np.asarray(q, dtype=np.int64)


def check_indices_compatible(mesh: TriMesh, idx0: Indices, idx1: Indices) -> None:
    """Raise a typed error unless two keyframes' indices can be matched on ``mesh``.

    Raises
    ------
    InputError
        Different ``N``, or index arrays that do not fit the mesh.
    TopologyError
        An index sum that breaks the index theorem ``Σ I_v + Σ I_b = N χ``.
    """
    if idx0.N != idx1.N:
        raise InputError(f"keyframes have different symmetry orders N={idx0.N} and N={idx1.N}")
    for k, idx in enumerate((idx0, idx1)):
        if idx.vertex.shape != (mesh.n_vertices,) or idx.boundary.shape != (mesh.n_boundary_loops,):
            raise InputError(
                f"keyframe {k}: indices for {idx.vertex.shape[0]} vertices and "
                f"{idx.boundary.shape[0]} loops do not fit the mesh ({mesh.n_vertices} vertices, "
                f"{mesh.n_boundary_loops} loops)"
            )
        if np.any(idx.vertex[~mesh.interior_vertices] != 0):
            v = int(np.flatnonzero(idx.vertex * ~mesh.interior_vertices)[0])
            raise InputError(f"keyframe {k}: boundary vertex {v} carries a vertex index")
        s = int(idx.vertex.sum() + idx.boundary.sum())
        if s != idx.N * mesh.chi:
            raise TopologyError(
                f"keyframe {k}: indices sum to {s}, but the index theorem requires "
                f"N·χ = {idx.N}·{mesh.chi} = {idx.N * mesh.chi} (wrong mesh or corrupted field?)"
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


def _lp_backend(method: str, lp_backend: Any | None) -> Any:
    if lp_backend is not None:
        return lp_backend
    if method == "lp":
        from polarinterp.backends.lp_highs import HighsSimplex

        return HighsSimplex()
    if method == "milp":
        from polarinterp.backends.lp_highs import HighsMILP

        return HighsMILP()
    if method == "cvxpy":
        from polarinterp.backends.lp_cvxpy import CvxpyLP

        return CvxpyLP()
    raise InputError(f"unknown matching method {method!r} (choose lp, milp, cvxpy, flow)")


def solve_signed_transport(
    C: np.ndarray,
    q0: np.ndarray,
    q1: np.ndarray,
    *,
    method: MatchMethod = "lp",
    lp_backend: Any | None = None,
) -> tuple[np.ndarray, str, str, float]:
    """Solve eq. (4) for a cost matrix.

    Parameters
    ----------
    C : (m, n) float
        Costs ``D²``.
    q0 : (m,) int
    q1 : (n,) int
    method : {"lp", "milp", "cvxpy", "flow"}
    lp_backend : LinearProgram, optional
        Overrides the backend ``method`` would pick (``"flow"`` ignores it).

    Returns
    -------
    plan : (m, n) int64
    status : str
    solver : str
    integrality_gap : float

    Raises
    ------
    SolverError
        Non-optimal solver status.
    """
    m, n = C.shape
    if m == 0 and n == 0:
        return np.zeros((0, 0), dtype=np.int64), "optimal", method, 0.0
    if method == "flow":
        return min_cost_flow_transport(C, q0, q1), "optimal", "ssp-flow", 0.0
    from polarinterp.solvers.lp import signed_transport_lp
    from polarinterp.solvers.status import require_optimal

    backend = _lp_backend(method, lp_backend)
    prob, _, _ = signed_transport_lp(C, q0, q1, integral=(method == "milp"))
    res = backend.solve_problem(prob)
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


def matching_sites(
    mesh: TriMesh,
    idx0: Indices,
    idx1: Indices,
    *,
    loops: str = "all",
    zero_sites: str = "auto",
) -> tuple[list[Site], np.ndarray, list[Site], np.ndarray]:
    """The sites of §5 and their indices: ``(sources, q0, targets, q1)``.

    Singular interior vertices and boundary loops (every loop for ``loops="all"``, only
    nonzero ones for ``"nonzero"``); with ``zero_sites`` the other side's singular
    vertices are added as index-0 sites (pair creation): when one keyframe has no site
    (``"auto"``), ``"always"`` or ``"never"``.

    Raises
    ------
    InputError, TopologyError
        Incompatible keyframes (:func:`check_indices_compatible`), bad options, or no
        site on one side only.
    """
    check_indices_compatible(mesh, idx0, idx1)
    if loops not in ("all", "nonzero"):
        raise InputError(f"loops must be 'all' or 'nonzero', got {loops!r}")
    if zero_sites not in ("auto", "always", "never"):
        raise InputError(f"zero_sites must be 'auto', 'always' or 'never', got {zero_sites!r}")
    src, q0 = _sites(mesh, idx0, loops)
    tgt, q1 = _sites(mesh, idx1, loops)
    if zero_sites == "always" or (zero_sites == "auto" and (not src) != (not tgt)):
        src0, tgt0 = list(src), list(tgt)
        src += [s for s in tgt0 if s[0] == "vertex" and s not in src0]
        tgt += [s for s in src0 if s[0] == "vertex" and s not in tgt0]
        q0 = np.concatenate([q0, np.zeros(len(src) - len(src0), dtype=np.int64)])
        q1 = np.concatenate([q1, np.zeros(len(tgt) - len(tgt0), dtype=np.int64)])
    if (not src) != (not tgt):
        raise TopologyError(
            "signed transport (eq. 4) is infeasible: one keyframe has no singularity or loop "
            "to match (set zero_sites to 'auto' to allow pair creation)"
        )
    return src, q0, tgt, q1


def match_indices(
    mesh: TriMesh,
    idx0: Indices,
    idx1: Indices,
    *,
    method: MatchMethod = "lp",
    geodesics: GeodesicOracle | SiteGeodesics | None = None,
    loops: Literal["all", "nonzero"] = "all",
    zero_sites: Literal["auto", "always", "never"] = "auto",
    lp_backend: Any | None = None,
) -> Matching:
    """Match the singularities and loop indices of two keyframes (§5).

    Parameters
    ----------
    mesh : TriMesh
    idx0, idx1 : Indices
        Integer indices of the keyframes (``PolarField.indices``).
    method : {"lp", "milp", "cvxpy", "flow"}
        See the module notes.
    geodesics : GeodesicOracle or SiteGeodesics, optional
        A prepared geodesic backend (default: Dijkstra on mesh edges).
    loops : {"all", "nonzero"}
        Which boundary loops are sites.
    zero_sites : {"auto", "always", "never"}
        Index-0 sites for pair creation / annihilation (see the module notes).
    lp_backend : LinearProgram, optional
        Explicit LP backend instance.

    Returns
    -------
    Matching

    Raises
    ------
    InputError, TopologyError
        Incompatible keyframes (see :func:`check_indices_compatible`).
    """
    t0 = time.perf_counter()
    sg = geodesics if isinstance(geodesics, SiteGeodesics) else SiteGeodesics(mesh, geodesics)
    src, q0, tgt, q1 = matching_sites(mesh, idx0, idx1, loops=loops, zero_sites=zero_sites)
    D = sg.distance_matrix(src, tgt)
    C = D**2
    plan, status, solver, gap = solve_signed_transport(
        C, q0, q1, method=method, lp_backend=lp_backend
    )
    obj = float((C * np.abs(plan)).sum())
    return Matching(
        sources=src,
        targets=tgt,
        q0=q0,
        q1=q1,
        plan=plan,
        cost=C,
        objective=obj,
        status=status,
        solver=solver,
        integrality_gap=gap,
        integral=gap <= INTEGRAL_TOL,
        time=time.perf_counter() - t0,
        extra={"site_geodesics": sg},
    )
