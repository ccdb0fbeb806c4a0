r"""Conformance checks of the nine stage contracts (one concept: what a stage must do).

Every ``check_<kind>(stage, *, heuristic=None)`` calls the stage on the inputs a real run
gives it (:func:`polarinterp.testing.pipeline.pipeline_case`: an annulus, a torus, an
N = 4 disk) and on small problems with known answers, through
:func:`~polarinterp.testing.base.check_pure_result` (plain-data results, equal on a
second call, inputs untouched), and raises :class:`ConformanceError` naming the first
broken promise. Three layers:

1. **contracts** — result types, shapes, dtypes, ``status`` a
   :data:`~polarinterp.status.RESULT_STATUSES` value, documented errors for bad input;
2. **invariants** — what every valid answer satisfies, checked from the mesh
   independently of polarinterp's implementations: the index theorem and the keyframe
   ends of a splat schedule, the prescriptions and the Poisson equation of eq. 6, the
   holonomy constraint of eq. 7, the per-loop constant and the keyframe ends of eq. 8,
   the edge-by-edge consistency of a reconstruction, unit rotations and fixed frames of
   eq. 9, the reported objectives recomputed;
3. **optimality** — the objective against an independent reference (an LP by scipy, a
   brute-force search over the integers of eq. 7, the exact built-ins for eq. 6 / 8 / 9).
   Checked for every implementation that is not ``heuristic`` and, for a heuristic one,
   whenever a result claims ``status == "optimal"`` (a claim is always checked).

And what a run that streams its frames relies on (:mod:`polarinterp.run.frame_pass`):
the per-frame inputs may be lazy :class:`~polarinterp.stages.frames.FrameArray` s (a
generator or detail solver gives the same answer); a reconstructor and a magnitude
interpolator called on a block of frames return those frames' rows of the whole call;
a detail interpolator's :meth:`~polarinterp.stages.DetailInterpolator.stream` hands out
the rows of its ``interpolate`` and the same objective and status (:data:`STREAM_ATOL`).

``heuristic`` defaults to whether the stage declares the ``"heuristic"`` capability
(:data:`polarinterp.records.HEURISTIC`). Tolerances: integers exact, invariants
``1e-8`` relative (``1e-6`` for iterative solvers' residuals), objectives ``1e-6``
relative.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from polarinterp.errors import InputError, PolarInterpError, TopologyError
from polarinterp.records import HEURISTIC
from polarinterp.status import RESULT_STATUSES
from polarinterp.testing.base import ConformanceError, check_pure_result
from polarinterp.testing.base import require as _require
from polarinterp.testing.pipeline import CASES, pipeline_case
from polarinterp.testing.problems import (
    matching_problem,
    reference_transport_objective,
    sync_case,
    transport_case,
)

__all__ = [
    "STAGE_CHECKS",
    "check_boundary_optimizer",
    "check_detail_interpolator",
    "check_generator_solver",
    "check_magnitude_interpolator",
    "check_matcher",
    "check_preprocessor",
    "check_reconstructor",
    "check_splatter",
    "check_stage",
    "check_synchronizer",
    "generator_reference",
]

TWO_PI = 2.0 * np.pi
#: Relative tolerance of recomputed objectives and of optimality comparisons.
OBJECTIVE_RTOL = 1e-6
#: Relative tolerance of equality invariants (constraints, Poisson equations).
INVARIANT_RTOL = 1e-8
#: Absolute tolerance between a block-by-block (streamed) answer and the whole call's.
STREAM_ATOL = 1e-9


def _lazy(a: Any, block: int = 2) -> Any:
    """``a`` (frames first) as a :class:`~polarinterp.stages.frames.FrameArray` of ``block``."""
    from polarinterp.stages.frames import FrameArray

    if a is None:
        return None
    arr = np.asarray(a, dtype=float)
    return FrameArray(arr.shape, arr.dtype, lambda k0, k1: arr[k0:k1].copy(), block)


def _blocks_of(n1: int) -> list[tuple[int, int]]:
    """Uneven blocks covering ``0..n1−1`` (one frame, two, the rest)."""
    cuts = sorted({0, min(1, n1), min(3, n1), n1})
    return [(a, b) for a, b in itertools.pairwise(cuts) if b > a]


def _what(stage: Any, kind: str) -> str:
    return f"{kind} '{getattr(stage, 'name', type(stage).__name__)}'"


def _is_heuristic(stage: Any, heuristic: bool | None) -> bool:
    if heuristic is not None:
        return bool(heuristic)
    return HEURISTIC in frozenset(getattr(stage, "capabilities", ()) or ())


def _status(what: str, status: Any, where: str) -> str:
    text = str(status)
    _require(text in RESULT_STATUSES,
             f"{what}: status {text!r} ({where}) is not one of {sorted(RESULT_STATUSES)} "
             "(a stage that cannot answer raises SolverError instead)")
    return text


def _must_be_optimal(heuristic: bool, status: str) -> bool:
    return (not heuristic) or status == "optimal"


def _close(a: float, b: float, rtol: float = OBJECTIVE_RTOL) -> bool:
    return abs(float(a) - float(b)) <= rtol * max(1.0, abs(float(b)))


def _shape(what: str, name: str, value: Any, shape: tuple[int, ...], kind: str = "f") -> np.ndarray:
    a = np.asarray(value)
    _require(a.shape == shape, f"{what}: {name} has shape {a.shape}, expected {shape}")
    if kind == "i":
        _require(a.size == 0 or np.issubdtype(a.dtype, np.integer),
                 f"{what}: {name} must be integer-typed, got {a.dtype}")
    elif kind == "c":
        _require(np.iscomplexobj(a), f"{what}: {name} must be complex, got {a.dtype}")
    else:
        _require(a.size == 0 or np.issubdtype(a.dtype, np.number),
                 f"{what}: {name} must be numeric, got {a.dtype}")
        _require(bool(np.all(np.isfinite(a))), f"{what}: {name} has non-finite entries")
    return a


def _raises(what: str, errors: tuple[type[BaseException], ...], fn: Any, *args: Any,
            why: str) -> None:
    try:
        fn(*args)
    except errors:
        return
    except PolarInterpError as err:
        raise ConformanceError(
            f"{what}: {why} must raise {' or '.join(e.__name__ for e in errors)}, "
            f"not {type(err).__name__}"
        ) from err
    raise ConformanceError(f"{what}: {why} must raise {' or '.join(e.__name__ for e in errors)}")


# -- preprocessor --------------------------------------------------------------------------
def check_preprocessor(stage: Any, *, heuristic: bool | None = None) -> None:
    """Polar decomposition (§3.1): the keyframe is reproduced and its indices are right.

    For every keyframe of the kit's cases: shapes and dtypes of every
    :class:`~polarinterp.stages.PolarKeyframe` field; the principal-matching connection
    and the integer indices (vertex, loop, generator) equal the reference's (they are
    properties of the field); the index theorem; ``curvature = K̄ + d0ᵀθ``; ``ψ_v`` of
    mean zero over the non-ear vertices (``mesh.ears``: the potential's constant enters
    eq. 6 through the keyframes);
    ``⋆1 d0 ψ_v + Hα + d1ᵀψ_f = θ`` on interior edges; the field's angles recovered from
    ``(ψ_v, α, ψ_f, θ0)`` (to ``1e-8``, modulo ``2π/N``); magnitudes passed through;
    vectors of the wrong shape raise ``InputError``.
    """
    from polarinterp.field.polar import polar_to_angles
    from polarinterp.numerics.connection import smooth_connection
    from polarinterp.stages.preprocessor import KeyframeField

    what = _what(stage, "preprocessor")
    for name in CASES:
        case = pipeline_case(name)
        m = case.mesh
        for i, (args, ref) in enumerate(case.calls["preprocessor"]):
            mesh, field = args
            p = check_pure_result(stage.decompose, mesh, field)
            where = f"case {name}, keyframe {i}"
            _require(int(p.N) == int(field.N), f"{what}: N {p.N} != {field.N} ({where})")
            theta = _shape(what, "theta", p.theta, (m.n_edges,))
            psi_v = _shape(what, "psi_v", p.psi_v, (m.n_vertices,))
            psi_f = _shape(what, "psi_f", p.psi_f, (m.n_faces,))
            alpha = _shape(what, "alpha", p.alpha, (2 * m.genus,))
            K = _shape(what, "curvature", p.curvature, (m.n_vertices,))
            mags = _shape(what, "magnitudes", p.magnitudes, (m.n_faces,))
            for attr, size in (("vertex_indices", m.n_vertices),
                               ("boundary_indices", m.n_boundary_loops),
                               ("generator_indices", 2 * m.genus)):
                got = _shape(what, attr, getattr(p, attr), (size,), "i")
                _require(np.array_equal(got, getattr(ref, attr)),
                         f"{what}: {attr} differ from principal matching's ({where})")
            total = int(np.sum(p.vertex_indices) + np.sum(p.boundary_indices))
            _require(total == p.N * m.chi,
                     f"{what}: indices sum to {total} != N·χ = {p.N * m.chi} ({where})")
            _require(np.allclose(theta, ref.theta, atol=1e-9),
                     f"{what}: theta is not the principal-matching connection ({where})")
            _require(np.allclose(K, m.angle_defect + m.d0.T @ theta, atol=1e-9),
                     f"{what}: curvature != K̄ + d0ᵀθ ({where})")
            keep = ~m.ears
            _require(abs(float(psi_v[keep].mean())) <= 1e-9 * max(1.0, float(np.abs(psi_v).max())),
                     f"{what}: ψ_v must have mean zero over the non-ear vertices ({where})")
            parts = smooth_connection(m, psi_v, alpha) + m.d1.T @ psi_f
            inner = m.interior_edges
            _require(np.allclose(parts[inner], theta[inner], atol=1e-8),
                     f"{what}: ⋆1 d0 ψ_v + Hα + d1ᵀψ_f != θ on interior edges ({where})")
            a = int(p.anchor_face)
            _require(0 <= a < m.n_faces, f"{what}: anchor_face {a} out of range ({where})")
            phi = polar_to_angles(m, psi_v, alpha, psi_f, 0.0)
            phi = phi + float(p.theta0) - phi[a]
            want = case.keyframes[i].angles
            err = np.abs(np.angle(np.exp(1j * p.N * (phi - want)))).max() / p.N
            _require(err < 1e-8, f"{what}: the polar parts give the field back only to "
                     f"{err:.2e} rad ({where})")
            want_mags = (np.linalg.norm(field.vectors, axis=1) if field.magnitudes is None
                         else np.asarray(field.magnitudes))
            _require(np.allclose(mags, want_mags), f"{what}: magnitudes not passed through")
    mesh, field = pipeline_case(CASES[0]).args("preprocessor")
    bad = KeyframeField(N=field.N, vectors=np.asarray(field.vectors)[:-1])
    _raises(what, (InputError,), stage.decompose, mesh, bad,
            why="vectors with one row too few")


# -- matcher -------------------------------------------------------------------------------
def check_matcher(matcher: Any, *, seeds: tuple[int, ...] = (0, 1, 2),
                  heuristic: bool | None = None) -> None:
    """Signed transport (eq. 4): integral plans meeting the marginals, the objective.

    Transport cases with random integer indices of both signs (``seeds``) and the kit's
    pipeline matchings (loops, zero sites): plan integral of shape ``cost.shape`` with
    row sums ``q0`` and column sums ``q1``, ``objective = Σ D²|T|``, a valid status;
    the optimum of scipy's HiGHS (optimality layer); unbalanced index sums raise
    ``TopologyError``.
    """
    heur = _is_heuristic(matcher, heuristic)
    what = _what(matcher, "matcher")
    problems = [(f"seed {s}", matching_problem(transport_case(seed=s)),
                 transport_case(seed=s)) for s in seeds]
    for name in CASES:
        (prob,) = pipeline_case(name).args("matcher")
        problems.append((f"case {name}", prob, None))
    for where, prob, case in problems:
        res = check_pure_result(matcher.match, prob)
        q0, q1 = np.asarray(prob.sources.index), np.asarray(prob.targets.index)
        C = np.asarray(prob.cost, dtype=float)
        plan = _shape(what, "plan", res.plan, C.shape, "i")
        _require(np.array_equal(plan.sum(1), q0) and np.array_equal(plan.sum(0), q1),
                 f"{what}: plan does not meet the marginals ({where})")
        obj = float((C * np.abs(plan)).sum())
        _require(abs(res.objective - obj) <= 1e-8 * max(1.0, obj),
                 f"{what}: reported objective {res.objective} != sum D2 |T| = {obj} ({where})")
        status = _status(what, res.status, where)
        _require(isinstance(res.solver, str), f"{what}: solver must be a str")
        if _must_be_optimal(heur, status) and C.size:
            from polarinterp.testing.problems import TransportCase

            ref = reference_transport_objective(
                case or TransportCase(D2=C, q0=q0.astype(np.int64), q1=q1.astype(np.int64))
            )
            _require(abs(obj - ref) <= OBJECTIVE_RTOL * max(1.0, ref),
                     f"{what}: objective {obj} is not optimal ({ref}) ({where})"
                     + ("" if not heur else "; it claims status 'optimal'"))
    case = transport_case(seed=0)
    bad = type(case)(D2=case.D2, q0=case.q0, q1=case.q1 + np.eye(1, case.q1.size, 0, np.int64)[0])
    _raises(what, (TopologyError,), matcher.match, matching_problem(bad),
            why="unbalanced index sums")


# -- splatter ------------------------------------------------------------------------------
def _edges(mesh: Any) -> set[tuple[int, int]]:
    F = np.asarray(mesh.F)
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    return {(int(a), int(b)) for a, b in np.unique(e, axis=0)}


def check_splatter(stage: Any, *, heuristic: bool | None = None) -> None:
    """Splatting (§6.1): a valid index schedule between the two keyframes.

    On every pipeline case: ``times`` echoed; integer ``vertex_indices (n+1, |V|)`` and
    ``boundary_budget (n+1, n_loops)``; frames 0 and n equal the keyframes' vertex and
    loop indices; every frame satisfies the index theorem ``Σ I_v + Σ I_b = Nχ``; no index
    on a boundary vertex; every path is a vertex path along mesh edges, at most one per
    travelling unit (a plan entry's units may travel in lanes).
    """
    what = _what(stage, "splatter")
    for name in CASES:
        case = pipeline_case(name)
        mesh, prob = case.args("splatter")
        res = check_pure_result(stage.splat, mesh, prob)
        where = f"case {name}"
        n = len(prob.times) - 1
        _require(np.allclose(res.times, prob.times), f"{what}: times not echoed ({where})")
        vi = _shape(what, "vertex_indices", res.vertex_indices, (n + 1, mesh.n_vertices), "i")
        bb = _shape(what, "boundary_budget", res.boundary_budget,
                    (n + 1, mesh.n_boundary_loops), "i")
        k0, k1 = case.result("preprocessor", 0), case.result("preprocessor", 1)
        for k, key in ((0, k0), (n, k1)):
            _require(np.array_equal(vi[k], key.vertex_indices)
                     and np.array_equal(bb[k], key.boundary_indices),
                     f"{what}: frame {k} differs from the keyframe's indices ({where})")
        sums = vi.sum(axis=1) + bb.sum(axis=1)
        bad = np.flatnonzero(sums != prob.N * mesh.chi)
        _require(bad.size == 0, f"{what}: frame {int(bad[0]) if bad.size else 0} breaks the "
                 f"index theorem (Σ = {int(sums[bad[0]]) if bad.size else 0} != N·χ = "
                 f"{prob.N * mesh.chi}) ({where})")
        _require(not np.any(vi[:, ~mesh.interior_vertices]),
                 f"{what}: an index sits on a boundary vertex ({where})")
        edges = _edges(mesh)
        _require(len(res.paths) <= int(np.abs(prob.plan).sum()),
                 f"{what}: more paths than travelling units ({where})")
        for p in res.paths:
            p = np.asarray(p)
            _require(p.ndim == 1 and (p.size == 0 or np.issubdtype(p.dtype, np.integer)),
                     f"{what}: a path must be a 1-D integer vertex array ({where})")
            _require(all((min(a, b), max(a, b)) in edges
                         for a, b in itertools.pairwise(int(v) for v in p)),
                     f"{what}: consecutive path vertices must share a mesh edge ({where})")


# -- boundary optimizer --------------------------------------------------------------------
def check_boundary_optimizer(stage: Any, *, heuristic: bool | None = None) -> None:
    """Eq. 6: potentials that honour every prescription, and the smoothest ones.

    On every pipeline case (the annulus has two loops with moving budgets): shapes;
    ``ψ^0, ψ^n`` the keyframes'; ``K^k_v = 2π I^k_v/N`` at interior vertices;
    ``Σ_{v∈b} K^k_v = 2π I^k_b/N`` per loop; ``Δ0 ψ^k = K^k − K̄`` (non-ear vertices);
    the objective ``½ Σ‖ψ^k − ψ^{k−1}‖²`` recomputed; the reference optimum (polarinterp's
    ``exact``) in the optimality layer.
    """
    heur = _is_heuristic(stage, heuristic)
    what = _what(stage, "boundary_optimizer")
    for name in CASES:
        case = pipeline_case(name)
        mesh, prob = case.args("boundary_optimizer")
        res = check_pure_result(stage.optimize, mesh, prob)
        where = f"case {name}"
        sched = prob.schedule
        n1 = np.asarray(sched.vertex_indices).shape[0]
        psi = _shape(what, "psi_v", res.psi_v, (n1, mesh.n_vertices))
        K = _shape(what, "curvature", res.curvature, (n1, mesh.n_vertices))
        status = _status(what, res.status, where)
        _require(int(res.iterations) >= 0 and float(res.residual) >= 0,
                 f"{what}: iterations and residual must be >= 0 ({where})")
        scale = max(1.0, float(np.abs(psi).max()))
        for k, want in ((0, prob.psi_start), (n1 - 1, prob.psi_end)):
            _require(np.allclose(psi[k], want, atol=INVARIANT_RTOL * scale),
                     f"{what}: frame {k} is not the keyframe's ψ_v ({where})")
        inner = mesh.interior_vertices
        Kint = TWO_PI * np.asarray(sched.vertex_indices) / prob.N
        _require(np.allclose(K[1:-1, inner], Kint[1:-1, inner], atol=1e-9),
                 f"{what}: K at interior vertices is not 2π I/N ({where})")
        budget = np.asarray(sched.boundary_budget)
        for b, loop in enumerate(mesh.boundary_loops):
            sums = K[1:-1, loop].sum(axis=1)
            _require(np.allclose(sums, TWO_PI * budget[1:-1, b] / prob.N, atol=1e-7),
                     f"{what}: loop {b}'s curvature does not sum to its budget ({where})")
        keep = ~mesh.ears
        lap = (mesh.laplacian @ psi.T).T
        err = np.abs(lap[:, keep] - (K - mesh.angle_defect)[:, keep]).max()
        _require(err <= 1e-6 * max(1.0, float(np.abs(K).max())),
                 f"{what}: Δ0 ψ != K − K̄ (max error {err:.2e}) ({where})")
        obj = 0.5 * float((np.diff(psi, axis=0) ** 2).sum())
        _require(_close(res.objective, obj),
                 f"{what}: reported objective {res.objective} != ½Σ‖Δψ‖² = {obj} ({where})")
        if _must_be_optimal(heur, status):
            ref = case.result("boundary_optimizer").objective
            _require(obj <= ref + OBJECTIVE_RTOL * max(1.0, ref),
                     f"{what}: objective {obj} is above the optimum {ref} ({where})")


# -- generator solver ----------------------------------------------------------------------
def _generator_terms(mesh: Any, prob: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``u`` ``(n+1, |E_int|)``, ``A`` ``(|E_int|, 2g)``, ``P⁻¹`` with ``θ^k = u^k + A I^k``."""
    N = int(prob.N)
    inner = mesh.interior_edges
    th = np.array(prob.theta_exact, dtype=float)
    th[:, ~inner] = 0.0
    Pinv = np.linalg.inv(mesh.period_matrix)
    H = np.asarray(mesh.harmonic)
    g = mesh.generator_defect[None, :] + (mesh.generators @ th.T).T
    u = th - (H @ (Pinv @ g.T)).T
    A = (TWO_PI / N) * (H @ Pinv)
    return u[:, inner], A[inner], Pinv


def generator_reference(mesh: Any, prob: Any, radius: int = 1) -> tuple[float, np.ndarray, bool]:
    """The best integer sequence of eq. 7 in a box around the relaxation (brute force).

    Dense least squares for the relaxation ``x*`` of the interior frames, then every
    integer point of ``[floor(x*) − radius, ceil(x*) + radius]`` is evaluated. The result
    is the global optimum when its objective is at most ``f* + ½ λ_min (radius+1)²``
    (every integer point outside the box costs at least that).

    Returns
    -------
    objective : float
    indices : ndarray of int64, shape (n+1, 2g)
    proven : bool
        Whether the box argument proves it globally optimal.
    """
    u, A, _ = _generator_terms(mesh, prob)
    n = u.shape[0] - 1
    d = A.shape[1]
    I0 = np.asarray(prob.indices_start, dtype=float)
    I1 = np.asarray(prob.indices_end, dtype=float)
    m = n - 1
    # residual of jump k (1..n): u^k − u^{k−1} + A (I^k − I^{k−1})
    D = np.zeros((n * A.shape[0], m * d))
    e = np.diff(u, axis=0).ravel().copy()
    rows = A.shape[0]
    for k in range(1, n + 1):
        r = slice((k - 1) * rows, k * rows)
        if k <= m:
            D[r, (k - 1) * d : k * d] += A
        if k >= 2:
            D[r, (k - 2) * d : (k - 1) * d] -= A
    e[:rows] -= A @ I0
    e[(n - 1) * rows :] += A @ I1
    G, b, c = D.T @ D, D.T @ e, float(e @ e)
    xs = np.linalg.solve(G, -b) if m else np.zeros(0)
    fstar = 0.5 * (xs @ G @ xs + 2 * b @ xs + c)
    axes = [np.arange(np.floor(v) - radius, np.ceil(v) + radius + 1) for v in xs]
    X = np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, m * d)
    vals = 0.5 * (np.einsum("ij,jk,ik->i", X, G, X) + 2 * X @ b + c)
    best = int(np.argmin(vals))
    bound = fstar + 0.5 * float(np.linalg.eigvalsh(G)[0] if m else 0.0) * (radius + 1) ** 2
    seq = np.vstack([I0, X[best].reshape(m, d), I1]).astype(np.int64)
    return float(vals[best]), seq, bool(vals[best] <= bound + 1e-12 * max(1.0, abs(bound)))


def _generator_problems() -> list[tuple[str, Any, Any]]:
    """The pipeline's torus and annulus problems and a synthetic torus one with far ends."""
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics.connection import exact_connection
    from polarinterp.stages.generator_solver import GeneratorProblem

    out = []
    for name in ("torus", "annulus"):
        mesh, prob = pipeline_case(name).args("generator_solver")
        out.append((f"case {name}", mesh, prob))
    mesh = TriMesh.builtin("torus:16")
    rng = np.random.default_rng(7)
    n = 4
    psi = np.cumsum(rng.normal(scale=0.4, size=(n + 1, mesh.n_vertices)), axis=0)
    prob = GeneratorProblem(
        N=2, times=np.arange(n + 1) / n, theta_exact=exact_connection(mesh, psi),
        indices_start=np.array([0, 0], dtype=np.int64),
        indices_end=np.array([3, -2], dtype=np.int64),
    )
    out.append(("synthetic torus (N=2, ends (0,0) → (3,−2))", mesh, prob))
    return out


def _check_once_per_cycle(what: str, idx: np.ndarray, prob: Any, where: str) -> None:
    """The continuity rule: ``J = I − C`` changes only on the cycles the keyframes force
    (``J^n ≠ J^0``), each exactly once, by the whole amount (``docs/continuity.md``)."""
    C = np.zeros_like(idx) if prob.crossings is None else np.asarray(prob.crossings)
    J = idx - C
    for c in range(J.shape[1]):
        steps = np.flatnonzero(np.diff(J[:, c]))
        forced = int(J[-1, c] - J[0, c])
        _require(len(steps) == (1 if forced else 0),
                 f"{what}: I − C of cycle {c} changes in {len(steps)} steps, expected "
                 f"{1 if forced else 0} (the keyframes force {forced:+d}) ({where})")


def check_generator_solver(stage: Any, *, heuristic: bool | None = None) -> None:
    """Eq. 7: integer generator indices, the harmonic part they imply, and the optimum.

    An implementation with ``solves_eq7`` false (the built-ins' ``changes: once``) is
    checked for the continuity rule (:func:`_check_once_per_cycle`) instead of eq. 7's
    optimum.

    Shapes ``(n+1, 2g)`` (``(n+1, 0)`` at genus 0), integer indices with the prescribed
    ends; the holonomy constraint ``Pα^k = 2πI^k/N − K̄_c − Gθ_ex^k``; the objective
    ``½Σ‖θ^k − θ^{k−1}‖²`` (``θ^k = θ_ex^k + Hα^k``, interior edges) recomputed;
    ``relaxed_objective`` not above it; a valid status; in the optimality layer, the
    objective of a brute-force search of the integers (:func:`generator_reference`).
    Wrongly shaped ``theta_exact`` raises ``InputError``.
    """
    from polarinterp.stages.generator_solver import GeneratorProblem

    heur = _is_heuristic(stage, heuristic) or not getattr(stage, "solves_eq7", True)
    what = _what(stage, "generator_solver")
    for where, mesh, prob in _generator_problems():
        res = check_pure_result(stage.solve, mesh, prob)
        n1, ng = np.asarray(prob.theta_exact).shape[0], 2 * mesh.genus
        alpha = _shape(what, "alpha", res.alpha, (n1, ng))
        idx = _shape(what, "indices", res.indices, (n1, ng), "i")
        status = _status(what, getattr(res, "status", "feasible"), where)
        _require(np.array_equal(idx[0], prob.indices_start)
                 and np.array_equal(idx[-1], prob.indices_end),
                 f"{what}: rows 0 and n must be the prescribed ends ({where})")
        if ng == 0:
            _require(_close(res.objective, 0.0), f"{what}: genus 0 objective must be 0")
            continue
        inner = mesh.interior_edges
        th = np.array(prob.theta_exact, dtype=float)
        th[:, ~inner] = 0.0
        rhs = TWO_PI * idx / prob.N - mesh.generator_defect[None, :] - (mesh.generators @ th.T).T
        lhs = (mesh.period_matrix @ alpha.T).T
        _require(np.allclose(lhs, rhs, atol=1e-8 * max(1.0, float(np.abs(rhs).max()))),
                 f"{what}: α breaks the holonomy constraint Pα = 2πI/N − K̄_c − Gθ_ex ({where})")
        theta = th + (np.asarray(mesh.harmonic) @ alpha.T).T
        obj = 0.5 * float((np.diff(theta[:, inner], axis=0) ** 2).sum())
        _require(_close(res.objective, obj),
                 f"{what}: reported objective {res.objective} != eq. 7 at the returned "
                 f"integers ({obj}) ({where})")
        relaxed = float(res.relaxed_objective)
        _require(np.isnan(relaxed) or relaxed <= obj + OBJECTIVE_RTOL * max(1.0, obj),
                 f"{what}: relaxed_objective {relaxed} is above the objective {obj} ({where})")
        if not getattr(stage, "solves_eq7", True):
            _check_once_per_cycle(what, idx, prob, where)
        if _must_be_optimal(heur, status):
            ref, _, _ = generator_reference(mesh, prob)
            _require(obj <= ref + OBJECTIVE_RTOL * max(1.0, ref),
                     f"{what}: objective {obj} is above the best integers found by brute "
                     f"force ({ref}) ({where})"
                     + ("; it claims status 'optimal'" if heur else ""))
    mesh, prob = pipeline_case("torus").args("generator_solver")
    bad = GeneratorProblem(prob.N, prob.times, np.asarray(prob.theta_exact)[:, :-1],
                           prob.indices_start, prob.indices_end)
    _raises(what, (InputError,), stage.solve, mesh, bad, why="theta_exact with |E|−1 columns")
    # streaming: theta_exact as a lazy FrameArray (the runner's form on long runs)
    whole = stage.solve(mesh, prob)
    lazy = GeneratorProblem(prob.N, prob.times, _lazy(prob.theta_exact), prob.indices_start,
                            prob.indices_end, prob.crossings)
    got = stage.solve(mesh, lazy)
    _require(np.array_equal(np.asarray(got.indices), np.asarray(whole.indices))
             and np.allclose(got.alpha, whole.alpha, atol=STREAM_ATOL)
             and abs(float(got.objective) - float(whole.objective))
             <= STREAM_ATOL * max(1.0, abs(float(whole.objective))),
             f"{what}: a lazy FrameArray theta_exact gives another answer (case torus)")


# -- detail interpolator -------------------------------------------------------------------
def check_detail_interpolator(stage: Any, *, heuristic: bool | None = None) -> None:
    """Eq. 8: a detail function per frame, constant along loops, with the keyframes' ends.

    Shape ``(n+1, |F|)``; rows 0 and n give the keyframes' detail connection
    ``d1ᵀψ_f``; one value per face group (``mesh.face_group``: constant along each
    boundary loop's faces); the objective ``½Σ‖θ^k − θ^{k−1}‖²`` with
    ``θ^k = connection^k + d1ᵀψ_f^k`` (interior edges) recomputed; a valid status;
    ``legalization`` ``None`` or a dict. Optimality (the exact closed form) is compared
    when no frame was legalised (a legalised answer solves a constrained problem).
    """
    heur = _is_heuristic(stage, heuristic)
    what = _what(stage, "detail_interpolator")
    for name in CASES:
        case = pipeline_case(name)
        mesh, prob = case.args("detail_interpolator")
        res = check_pure_result(stage.interpolate, mesh, prob)
        where = f"case {name}"
        g = np.asarray(prob.connection, dtype=float)
        n1 = g.shape[0]
        psi = _shape(what, "psi_f", res.psi_f, (n1, mesh.n_faces))
        status = _status(what, res.status, where)
        _require(int(res.iterations) >= 0, f"{what}: iterations must be >= 0 ({where})")
        legal = res.legalization
        _require(legal is None or isinstance(legal, dict),
                 f"{what}: legalization must be None or a dict ({where})")
        inner = mesh.interior_edges
        d1T = mesh.d1.T
        for k, want in ((0, prob.psi_f_start), (n1 - 1, prob.psi_f_end)):
            _require(np.allclose((d1T @ psi[k])[inner], (d1T @ np.asarray(want))[inner],
                                 atol=1e-8),
                     f"{what}: frame {k} is not the keyframe's detail function ({where})")
        grp = np.asarray(mesh.face_group)
        for k in range(n1):
            lo = np.full(mesh.n_face_groups, np.inf)
            hi = np.full(mesh.n_face_groups, -np.inf)
            np.minimum.at(lo, grp, psi[k])
            np.maximum.at(hi, grp, psi[k])
            _require(float((hi - lo).max()) <= 1e-9 * max(1.0, float(np.abs(psi[k]).max())),
                     f"{what}: ψ_f of frame {k} is not constant along a boundary loop ({where})")
        theta = g + (d1T @ psi.T).T
        obj = 0.5 * float((np.diff(theta[:, inner], axis=0) ** 2).sum())
        _require(_close(res.objective, obj),
                 f"{what}: reported objective {res.objective} != eq. 8 at ψ_f ({obj}) ({where})")
        corrected = bool(legal and legal.get("corrected_frames"))
        if _must_be_optimal(heur, status) and not corrected:
            ref = case.result("detail_interpolator").objective
            _require(obj <= ref + OBJECTIVE_RTOL * max(1.0, ref),
                     f"{what}: objective {obj} is above the optimum {ref} ({where})")
        _check_detail_stream(stage, what, mesh, prob, res, where)


def _check_detail_stream(stage: Any, what: str, mesh: Any, prob: Any, res: Any,
                         where: str) -> None:  # fmt: skip
    """``stream`` on lazy inputs, in uneven blocks: ``interpolate``'s rows and summary."""
    from dataclasses import replace

    from polarinterp.stages.detail_interpolator import DetailSequence

    lazy = replace(prob, connection=_lazy(prob.connection), offsets=_lazy(prob.offsets))
    psi = np.asarray(res.psi_f, dtype=float)
    again = stage.interpolate(mesh, lazy)
    _require(np.allclose(np.asarray(again.psi_f, dtype=float), psi, atol=STREAM_ATOL),
             f"{what}: a lazy FrameArray connection gives another psi_f ({where})")
    if not hasattr(stage, "stream"):  # not a DetailInterpolator subclass: the runner
        return  # then solves it whole (interpolate) and slices the rows itself
    stream = stage.stream(mesh, lazy)
    for a, b in _blocks_of(psi.shape[0]):
        rows = _shape(what, f"stream.frames({a}, {b})", stream.frames(a, b),
                      (b - a, mesh.n_faces))  # fmt: skip
        _require(np.allclose(rows, psi[a:b], atol=STREAM_ATOL),
                 f"{what}: stream frames {a}..{b - 1} differ from interpolate's ({where})")
    summary = stream.result()
    _require(isinstance(summary, DetailSequence) and summary.psi_f is None,
             f"{what}: stream().result() must be a DetailSequence with psi_f None ({where})")
    _require(abs(float(summary.objective) - float(res.objective))
             <= OBJECTIVE_RTOL * max(1.0, abs(float(res.objective))),
             f"{what}: the stream's objective {summary.objective} != interpolate's "
             f"{res.objective} ({where})")
    _require(str(summary.status) == str(res.status),
             f"{what}: the stream's status {summary.status!r} != {res.status!r} ({where})")


# -- reconstructor -------------------------------------------------------------------------
def check_reconstructor(stage: Any, *, heuristic: bool | None = None) -> None:
    """§9 reconstruction: unit vectors consistent with the connection across every edge.

    ``vectors`` complex ``(n+1, |F|)`` of modulus 1; ``residual`` ``(n+1,)``, finite and
    non-negative; for the kit's exact interpolants every interior edge ``e = (L, R)``
    satisfies ``w_R = e^{iN(ρ_e + θ_e)} w_L`` for the power forms ``w = v^N`` with
    ``θ = connection + d1ᵀψ_f`` (to ``1e-7``; a global rotation per frame is free).
    """
    what = _what(stage, "reconstructor")
    for name in CASES:
        case = pipeline_case(name)
        mesh, prob = case.args("reconstructor")
        res = check_pure_result(stage.reconstruct, mesh, prob)
        where = f"case {name}"
        g = np.asarray(prob.connection, dtype=float)
        n1, N = g.shape[0], int(prob.N)
        v = _shape(what, "vectors", res.vectors, (n1, mesh.n_faces), "c")
        _require(bool(np.all(np.isfinite(v))) and np.allclose(np.abs(v), 1.0, atol=1e-9),
                 f"{what}: vectors must have modulus 1 ({where})")
        r = _shape(what, "residual", res.residual, (n1,))
        _require(bool(np.all(r >= 0)), f"{what}: residual must be >= 0 ({where})")
        t = mesh.topology
        it = np.flatnonzero(t.interior)
        L, R = t.edge_faces[it, 0], t.edge_faces[it, 1]
        theta = g + (mesh.d1.T @ np.asarray(prob.psi_f, dtype=float).T).T
        w = v**N
        rot = np.exp(1j * N * (mesh.transport[it][None, :] + theta[:, it]))
        err = float(np.abs(w[:, R] - rot * w[:, L]).max(initial=0.0))
        _require(err < 1e-7, f"{what}: the vectors disagree with the connection across an "
                 f"edge by {err:.2e} ({where})")
        # streaming: blocks of frames give those frames' rows of the whole call
        from dataclasses import replace

        conn, psi_f = np.asarray(prob.connection), np.asarray(prob.psi_f)
        for a, b in _blocks_of(n1):
            part = stage.reconstruct(mesh, replace(prob, connection=conn[a:b], psi_f=psi_f[a:b]))
            vb = _shape(what, f"vectors of frames {a}..{b - 1}", part.vectors,
                        (b - a, mesh.n_faces), "c")  # fmt: skip
            _require(np.allclose(vb, v[a:b], atol=1e-9) and np.allclose(
                _shape(what, "residual", part.residual, (b - a,)), r[a:b], atol=1e-9),
                f"{what}: reconstructing frames {a}..{b - 1} alone differs from the same "
                f"frames of one call with every frame ({where})")


# -- synchronizer --------------------------------------------------------------------------
def check_synchronizer(sync: Any, *, tol: float = 1e-4, heuristic: bool | None = None) -> None:
    """Eq. 9: unit rotations, the fixed frames exactly, the objective and the optimum.

    Chains with a known answer (:func:`~polarinterp.testing.problems.sync_case`) and the
    pipeline's power-form chains: ``z`` unit of shape ``(m,)``, equal to the fixed values
    at the fixed frames, ``objective = z*Cz`` recomputed, a valid status; in the
    optimality layer, the known rotations (to ``tol``) and the exact chain optimum; a
    non-Hermitian ``C`` raises ``InputError``.
    """
    from polarinterp.stages.synchronizer import SynchronizationProblem

    heur = _is_heuristic(sync, heuristic)
    what = _what(sync, "synchronizer")
    # (where, problem, known rotations or None, exact optimum or None)
    problems: list[tuple[str, Any, Any, float | None]] = [
        (f"seed {s}", sync_case(seed=s).problem(), sync_case(seed=s).z, None) for s in (0, 1)
    ]
    for name in CASES:
        (prob,) = pipeline_case(name).args("synchronizer")
        exact = pipeline_case(name).result("synchronizer").objective  # the exact chain's
        problems.append((f"case {name}", prob, None, float(exact)))
    for where, prob, known, best in problems:
        res = check_pure_result(sync.synchronize, prob)
        C = np.asarray(prob.C)
        z = _shape(what, "z", res.z, (C.shape[0],), "c")
        _require(np.allclose(np.abs(z), 1, atol=1e-9), f"{what}: z must be unit ({where})")
        for i, a in zip(np.asarray(prob.fixed_index), np.asarray(prob.fixed_value), strict=True):
            _require(abs(z[int(i)] - a) < 1e-9, f"{what}: fixed frame {int(i)} not honoured")
        obj = float(np.real(np.vdot(z, C @ z)))
        _require(_close(res.objective, obj),
                 f"{what}: reported objective {res.objective} != z*Cz = {obj} ({where})")
        status = _status(what, res.status, where)
        _require(isinstance(res.solver, str), f"{what}: solver must be a str")
        if _must_be_optimal(heur, status):
            claim = "; it claims status 'optimal'" if heur else ""
            if best is not None:
                _require(obj >= best - OBJECTIVE_RTOL * max(1.0, abs(best)),
                         f"{what}: objective {obj} below the optimum {best} ({where}){claim}")
            if known is not None:
                err = float(np.abs(z - known).max())
                _require(err < tol, f"{what}: rotations off by {err:.2e} ({where}){claim}")
    case = sync_case(seed=0)
    C = np.array(case.C)
    C[1, 0] += 1.0  # no longer Hermitian
    bad = SynchronizationProblem(C=C, fixed_index=case.problem().fixed_index,
                                 fixed_value=case.problem().fixed_value)
    _raises(what, (InputError,), sync.synchronize, bad, why="a non-Hermitian C")


# -- magnitude interpolator ----------------------------------------------------------------
def check_magnitude_interpolator(interp: Any, mesh: Any = None, *,
                                 heuristic: bool | None = None) -> None:
    """Magnitudes: ends reproduced, positive, unit inputs stay unit (and the pipeline's).

    ``mesh`` (optional) is passed to ``interpolate`` for the synthetic problem; the
    pipeline cases pass their own.
    """
    from polarinterp.stages.magnitude_interpolator import MagnitudeProblem

    what = _what(interp, "magnitude_interpolator")
    rng = np.random.default_rng(0)
    times = np.linspace(0, 1, 6)
    a, b = rng.uniform(0.5, 2, 20), rng.uniform(0.5, 2, 20)
    problems = [("random", mesh, MagnitudeProblem(times, a, b))]
    for name in CASES:
        m, prob = pipeline_case(name).args("magnitude_interpolator")
        problems.append((f"case {name}", m, prob))
    for where, m, prob in problems:
        res = check_pure_result(interp.interpolate, m, prob)
        shape = (len(prob.times), np.asarray(prob.start).size)
        out = _shape(what, "magnitudes", res.magnitudes, shape)
        _require(np.allclose(out[0], prob.start) and np.allclose(out[-1], prob.end),
                 f"{what}: ends not reproduced ({where})")
        _require(bool(np.all(out > 0)), f"{what}: magnitudes must stay positive ({where})")
        # streaming: a block of times between the ends gives those rows of the whole call
        times_all = np.asarray(prob.times)
        for a, b in _blocks_of(len(times_all)):
            tb = np.concatenate([times_all[:1], times_all[a:b], times_all[-1:]])
            part = interp.interpolate(m, MagnitudeProblem(tb, prob.start, prob.end))
            rows = _shape(what, f"magnitudes of times {a}..{b - 1}", part.magnitudes,
                          (b - a + 2, shape[1]))[1:-1]  # fmt: skip
            _require(np.allclose(rows, out[a:b], rtol=1e-12, atol=1e-12),
                     f"{what}: the magnitudes of times {a}..{b - 1} alone differ from those "
                     f"rows of one call with every time ({where})")
    ones = np.ones(20)
    unit = np.asarray(interp.interpolate(mesh, MagnitudeProblem(times, ones, ones)).magnitudes)
    _require(np.allclose(unit, 1), f"{what}: unit inputs must stay unit")


#: Stage kind → its check (every kind of :data:`polarinterp.records.STAGE_KINDS`).
STAGE_CHECKS = {
    "preprocessor": check_preprocessor,
    "matcher": check_matcher,
    "splatter": check_splatter,
    "boundary_optimizer": check_boundary_optimizer,
    "generator_solver": check_generator_solver,
    "detail_interpolator": check_detail_interpolator,
    "reconstructor": check_reconstructor,
    "synchronizer": check_synchronizer,
    "magnitude_interpolator": check_magnitude_interpolator,
}


def check_stage(stage: Any, *, heuristic: bool | None = None) -> None:
    """The checks of a stage instance's kind (``stage.stage``): contracts, invariants and,
    unless it is heuristic (its ``"heuristic"`` capability, or ``heuristic=True``),
    optimality.

    Raises
    ------
    ConformanceError
        Naming the stage, the broken promise and the case.
    """
    kind = getattr(stage, "stage", None)
    _require(kind in STAGE_CHECKS,
             f"{stage!r}: stage kind {kind!r} is not one of {', '.join(STAGE_CHECKS)}")
    STAGE_CHECKS[kind](stage, heuristic=heuristic)
