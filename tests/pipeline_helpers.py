"""Helpers of the stage and pipeline tests: keyframes, stage problems, one stage call each.

Every helper builds the contract dataclasses of :mod:`polarinterp.stages` from the polar
parts of designed keyframes (:func:`polarinterp.field.decompose`) and calls one stage
class of ``polarinterp/plugins/<stage_kind>.py`` directly, the way the runner
(:func:`polarinterp.run.run_stages`) chains them. :func:`interp` is the Python API
(:func:`polarinterp.run.interpolate`) with the choices these tests were written for.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any, NamedTuple

import numpy as np
from polarinterp.plugins.boundary_optimizer import CGBoundaryOptimizer, ExactBoundaryOptimizer
from polarinterp.plugins.detail_interpolator import (
    CGDetailInterpolator,
    ClosedDetailInterpolator,
)
from polarinterp.plugins.generator_solver import (
    DPGeneratorSolver,
    FixedGeneratorSolver,
    GreedyGeneratorSolver,
)
from polarinterp.plugins.magnitude_interpolator import (
    LinearMagnitudeInterpolator,
    LogMagnitudeInterpolator,
)
from polarinterp.plugins.matcher import CvxpyMatcher, FlowMatcher, LPMatcher, MILPMatcher
from polarinterp.plugins.reconstructor import LSQReconstructor, TreeReconstructor
from polarinterp.plugins.splatter import splat
from polarinterp.plugins.synchronizer import (
    ChainSynchronizer,
    EigenSynchronizer,
    SDPSynchronizer,
)

from polarinterp.field import NRoSyField, decompose
from polarinterp.field.design import design_from_indices, design_smoothest
from polarinterp.field.matching import Indices
from polarinterp.field.polar import PolarField
from polarinterp.mesh import TriMesh
from polarinterp.numerics.connection import exact_connection, smooth_connection
from polarinterp.numerics.geodesics import Site, SiteGeodesics, site_geodesics
from polarinterp.numerics.power_forms import (
    chain_synchronization_matrix,
    power_forms,
)
from polarinterp.numerics.sites import matching_problem
from polarinterp.run import Result, interpolate, interpolate_keyframes
from polarinterp.run.keyframes import keyframe_indices  # noqa: F401 (the runner's, for tests)
from polarinterp.stages import (
    BoundaryProblem,
    CurvatureSchedule,
    DetailProblem,
    DetailSequence,
    GeneratorProblem,
    GeneratorSequence,
    MagnitudeProblem,
    Matching,
    MatchingProblem,
    PotentialSequence,
    ReconstructionProblem,
    Synchronization,
    SynchronizationProblem,
)

MATCHERS = {"lp": LPMatcher, "milp": MILPMatcher, "cvxpy": CvxpyMatcher, "flow": FlowMatcher}
BOUNDARY = {"exact": ExactBoundaryOptimizer, "cg": CGBoundaryOptimizer}
GENERATORS = {
    "dp": DPGeneratorSolver,
    "greedy": GreedyGeneratorSolver,
    "fixed": FixedGeneratorSolver,
}
DETAIL = {"closed": ClosedDetailInterpolator, "cg": CGDetailInterpolator}
RECONSTRUCTORS = {"tree": TreeReconstructor, "lsq": LSQReconstructor}
MAGNITUDES = {"log": LogMagnitudeInterpolator, "linear": LinearMagnitudeInterpolator}

#: Stage kinds whose wall time every run records.
TIMED_STAGES = (
    "matcher",
    "splatter",
    "boundary_optimizer",
    "generator_solver",
    "detail_interpolator",
    "synchronizer",
)


# ------------------------------------------------------------------ keyframes
def nearest(mesh: TriMesh, p: Any) -> int:
    """The interior vertex nearest to point ``p``."""
    inner = np.flatnonzero(mesh.interior_vertices)
    return int(inner[np.argmin(np.linalg.norm(mesh.V[inner] - np.asarray(p), axis=1))])


def design(mesh: TriMesh, N: int, sings: Any, **kw: Any) -> NRoSyField:
    """A designed keyframe with index ``i`` at the vertex nearest to each ``(p, i)``."""
    return design_from_indices(mesh, N, {nearest(mesh, p): i for p, i in sings}, **kw).field


def smoothest_pair(spec: str, N: int, seed: int = 1) -> tuple[TriMesh, NRoSyField, NRoSyField]:
    """Two smoothest N-RoSy keyframes on a built-in mesh (the second with two constraints)."""
    m = TriMesh.builtin(spec)
    f0 = design_smoothest(m, N, seed=seed)
    f1 = design_smoothest(m, N, align={0: 0.3, m.n_faces // 2: 1.0}, seed=seed)
    return m, f0, f1


def times(n: int) -> np.ndarray:
    """Frame times ``k/n``, ``(n+1,)``."""
    return np.arange(n + 1) / n


def curvature(mesh: TriMesh, psi_v: np.ndarray) -> np.ndarray:
    """``K = K̄ + Δ0 ψ_v`` of a keyframe ``(|V|,)``."""
    return mesh.angle_defect + mesh.laplacian @ np.asarray(psi_v, dtype=float)


# ------------------------------------------------------------------ §5 matcher
def match(
    mesh: TriMesh,
    idx0: Indices,
    idx1: Indices,
    method: str = "lp",
    *,
    geodesics: SiteGeodesics | None = None,
    loops: str = "all",
    zero_sites: str = "auto",
) -> tuple[MatchingProblem, Matching]:
    """The matching problem of two keyframes (edge-Dijkstra costs by default) and its plan."""
    sg = geodesics if geodesics is not None else site_geodesics(mesh, None)
    problem = matching_problem(mesh, idx0, idx1, sg, loops=loops, zero_sites=zero_sites)
    return problem, MATCHERS[method]().match(problem)


def transfers(problem: MatchingProblem, matching: Matching) -> list[tuple[Site, Site, int]]:
    """Nonzero plan entries ``(source, target, T_ij)`` in row-major order."""
    src, tgt = problem.sources.as_list(), problem.targets.as_list()
    plan = np.asarray(matching.plan)
    return [(src[i], tgt[j], int(plan[i, j])) for i, j in zip(*np.nonzero(plan), strict=True)]


def segment_transfers(result: Result, segment: int = 0) -> list[tuple[Site, Site, int]]:
    """:func:`transfers` of one segment of a run."""
    st = result.segments[segment].stages
    return transfers(st["matching_problem"], st["matcher"])


# ------------------------------------------------------------------ §6.1 splatter
def splat_matching(
    mesh: TriMesh, problem: MatchingProblem, matching: Matching, n: int, **kw: Any
) -> CurvatureSchedule:
    """:func:`polarinterp.plugins.splatter.splat` of a matching (edge-Dijkstra paths)."""
    return splat(mesh, problem.sources, problem.targets, matching.plan, n, **kw)


def index_sums(schedule: CurvatureSchedule) -> np.ndarray:
    """``Σ I_v + Σ I_b`` per frame ``(n+1,)``."""
    return schedule.vertex_indices.sum(axis=1) + schedule.boundary_budget.sum(axis=1)


@dataclass(frozen=True)
class Case:
    """Two designed keyframes, their polar parts, their matching and its schedule."""

    mesh: TriMesh
    f0: NRoSyField
    f1: NRoSyField
    p0: PolarField
    p1: PolarField
    problem: MatchingProblem
    matching: Matching
    schedule: CurvatureSchedule

    @property
    def n(self) -> int:
        return int(self.schedule.times.shape[0]) - 1


def prepare(spec: str, N: int, s0: Any, s1: Any, n: int, k0=None, k1=None, **splat_kw) -> Case:  # type: ignore[no-untyped-def]
    """Design, decompose, match (``lp``) and splat two keyframes on a built-in mesh."""
    m = TriMesh.builtin(spec)
    d0 = design_from_indices(m, N, {nearest(m, p): i for p, i in s0}, **(k0 or {}))
    d1 = design_from_indices(m, N, {nearest(m, p): i for p, i in s1}, **(k1 or {}))
    p0, p1 = decompose(m, d0.field), decompose(m, d1.field)
    problem, mt = match(m, p0.indices, p1.indices)
    schedule = splat_matching(m, problem, mt, n, **splat_kw)
    return Case(m, d0.field, d1.field, p0, p1, problem, mt, schedule)


@cache
def case(name: str) -> Case:
    """The stage tests' cases, built once per session: ``annulus``, ``disk4``, ``torus``."""
    if name == "annulus":
        return prepare(
            "annulus:12",
            1,
            [((0.7, 0, 0), 1)],
            [((-0.7, 0, 0), 1)],
            8,
            k0={"boundary": {0: -1, 1: 0}},
            k1={"boundary": {0: 0, 1: -1}},
        )
    if name == "disk4":
        pts = [(0.5 * np.cos(a), 0.5 * np.sin(a), 0) for a in np.arange(4) * np.pi / 2 + np.pi / 4]
        return prepare("disk:12", 4, [(p, 1) for p in pts], [(p, -1) for p in pts], 6)
    if name == "torus":
        return prepare(
            "torus:48",
            1,
            [((1.5, 0, 0.4), 1), ((1.5, 0, -0.4), -1)],
            [((-1.5, 0, 0.4), 1), ((-1.5, 0, -0.4), -1)],
            10,
        )
    raise KeyError(name)


# ------------------------------------------------------------------ §6.2 eq. 6
def potentials(
    mesh: TriMesh,
    N: int,
    schedule: CurvatureSchedule,
    psi0: np.ndarray,
    psi1: np.ndarray,
    method: str = "exact",
    **options: Any,
) -> PotentialSequence:
    """Eq. 6 by boundary optimizer ``method`` with the keyframes' potentials given."""
    psi0, psi1 = np.asarray(psi0, dtype=float), np.asarray(psi1, dtype=float)
    problem = BoundaryProblem(N, schedule, curvature(mesh, psi0), curvature(mesh, psi1), psi0, psi1)
    return BOUNDARY[method](options).optimize(mesh, problem)


# ------------------------------------------------------------------ §7 eq. 7
def generator_problem(N: int, theta_exact: np.ndarray, I0: Any, I1: Any) -> GeneratorProblem:
    """Eq. 7's input for ``θ_exact`` ``(n+1, |E|)`` and the end generator indices."""
    th = np.asarray(theta_exact, dtype=float)
    return GeneratorProblem(
        N,
        times(th.shape[0] - 1),
        th,
        np.asarray(I0, dtype=np.int64),
        np.asarray(I1, dtype=np.int64),
    )


def generators(
    mesh: TriMesh,
    N: int,
    psi_v: np.ndarray,
    I0: Any,
    I1: Any,
    method: str = "greedy",
    **options: Any,
) -> GeneratorSequence:
    """Eq. 7 by generator solver ``method`` for the potentials ``psi_v`` ``(n+1, |V|)``."""
    problem = generator_problem(N, exact_connection(mesh, psi_v), I0, I1)
    return GENERATORS[method](options).solve(mesh, problem)


# ------------------------------------------------------------------ §8 eq. 8
def detail(
    mesh: TriMesh,
    psi_v: np.ndarray,
    alpha: np.ndarray,
    psi_f0: np.ndarray,
    psi_f1: np.ndarray,
    method: str = "closed",
    *,
    N: int | None = None,
    **options: Any,
) -> DetailSequence:
    """Eq. 8 by detail interpolator ``method`` (no legalisation unless asked for)."""
    options.setdefault("legalize", False)
    g = smooth_connection(mesh, psi_v, alpha)
    problem = DetailProblem(times(g.shape[0] - 1), psi_f0, psi_f1, g, N)
    return DETAIL[method](options).interpolate(mesh, problem)


# ------------------------------------------------------------------ §9
class Frames(NamedTuple):
    """Reconstructed angles ``(n+1, |F|)`` (0 at the anchor face) and per-frame residual."""

    angles: np.ndarray
    residual: np.ndarray


def reconstruct(
    mesh: TriMesh,
    N: int,
    psi_v: np.ndarray,
    alpha: np.ndarray,
    psi_f: np.ndarray,
    method: str = "tree",
) -> Frames:
    """§9 reconstruction by ``method``, anchored at the dual tree's root."""
    problem = ReconstructionProblem(
        N, smooth_connection(mesh, psi_v, alpha), psi_f, anchor_face=int(mesh.dual_tree.root)
    )
    fv = RECONSTRUCTORS[method]().reconstruct(mesh, problem)
    return Frames(np.angle(fv.vectors), np.asarray(fv.residual))


class Synced(NamedTuple):
    """Synchronised angles, rotations ``γ``, eq. 9's objective (minimised), the raw result."""

    angles: np.ndarray
    gamma: np.ndarray
    objective: float
    result: Synchronization


def synchronize(
    mesh: TriMesh,
    N: int,
    angles: np.ndarray,
    key0: np.ndarray,
    key1: np.ndarray,
    method: str = "chain",
    *,
    weights: str = "uniform",
) -> Synced:
    """Eq. 9 by synchroniser ``method`` on the power forms (``sdp``: cvxpy's default SCS)."""
    W, z0, zn = power_forms(mesh, N, angles, key0, key1, weights=weights)
    n = W.shape[0] - 1
    problem = SynchronizationProblem(
        chain_synchronization_matrix(W),
        np.array([0, n], dtype=np.int64),
        np.array([z0, zn], dtype=np.complex128),
    )
    if method == "sdp":
        from polarinterp.backends.sdp_cvxpy import CvxpySDP

        stage: Any = SDPSynchronizer(backends={"sdp": CvxpySDP()})
    else:
        stage = {"chain": ChainSynchronizer, "eigen": EigenSynchronizer}[method]()
    res = stage.synchronize(problem)
    gamma = np.angle(np.asarray(res.z))
    return Synced(angles + gamma[:, None] / N, gamma, _chain_objective(W, gamma), res)


def _chain_objective(W: np.ndarray, gamma: np.ndarray) -> float:
    """``Σ_k ‖e^{iγ_k} W^k − e^{iγ_{k-1}} W^{k-1}‖²`` (eq. 9's objective, from its definition)."""
    Z = np.exp(1j * np.asarray(gamma, dtype=float))[:, None] * W
    return float((np.abs(np.diff(Z, axis=0)) ** 2).sum())


def magnitudes(m0: np.ndarray, m1: np.ndarray, t: np.ndarray, method: str = "log") -> np.ndarray:
    """Per-face magnitudes ``(n+1, |F|)`` by magnitude interpolator ``method``."""
    return MAGNITUDES[method]().interpolate(None, MagnitudeProblem(t, m0, m1)).magnitudes


# ------------------------------------------------------------------ the Python API
@cache
def _pm() -> Any:
    from polarinterp.registry import get_plugin_manager

    return get_plugin_manager(autoload=False)


def _backends(backends: dict[str, Any] | None) -> dict[str, Any]:
    # edge-Dijkstra geodesics: what these tests were written with (the config default is heat)
    return {"geodesic": "dijkstra", **(backends or {})}


def interp(
    mesh: TriMesh,
    f0: NRoSyField,
    f1: NRoSyField,
    n: Any,
    *,
    stages: dict[str, Any] | None = None,
    backends: dict[str, Any] | None = None,
) -> Result:
    """:func:`polarinterp.run.interpolate` with the built-in stages and Dijkstra geodesics."""
    return interpolate(mesh, f0, f1, n, stages=stages, backends=_backends(backends), pm=_pm())


def interp_keyframes(
    mesh: TriMesh,
    fields: list[NRoSyField],
    n: Any,
    *,
    times: Any = None,
    stages: dict[str, Any] | None = None,
    backends: dict[str, Any] | None = None,
) -> Result:
    """:func:`polarinterp.run.interpolate_keyframes`, choices as :func:`interp`."""
    return interpolate_keyframes(
        mesh, fields, n, times=times, stages=stages, backends=_backends(backends), pm=_pm()
    )


def no_spread(**stages: Any) -> dict[str, Any]:
    """Stage choices with plain snapping (the splatter's ``spread: false``) plus ``stages``."""
    return {"splatter": {"name": "geodesic", "options": {"spread": False}}, **stages}
