"""The kit's stage checks: every built-in passes; heuristics pass without optimality; each
check catches an implementation that breaks its contract, an invariant or optimality."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np
import pytest

from polarinterp.hookspecs import hookimpl
from polarinterp.records import STAGE_KINDS
from polarinterp.registry import get_plugin_manager
from polarinterp.stages import (
    Matcher,
    Matching,
    MatchingProblem,
    Synchronization,
    SynchronizationProblem,
    Synchronizer,
)
from polarinterp.testing import (
    STAGE_CHECKS,
    ConformanceError,
    check_generator_solver,
    check_matcher,
    check_plugin,
    check_stage,
    check_synchronizer,
    generator_reference,
    pipeline_case,
)

pytest.importorskip("polarinterp.plugins")


def _built(rec: Any, pm: Any) -> Any:
    backends = {}
    for kind in rec.backend_kinds:
        caps = rec.required_backend_capabilities() if kind == rec.backend_kind else frozenset()
        backends[kind] = pm.default_backend(kind, caps).create()
    return rec.create(None, backends)


def test_every_stage_kind_has_a_check() -> None:
    assert set(STAGE_CHECKS) == set(STAGE_KINDS)


_PM = get_plugin_manager(autoload=False)


@pytest.mark.parametrize("rec", [r for r in _PM.stages() if r.available()],
                         ids=lambda r: f"{r.stage}:{r.name}")
def test_every_builtin_stage_passes(rec) -> None:
    check_stage(_built(rec, _PM))


def test_builtin_heuristics_are_declared() -> None:
    heuristic = {r.label for r in _PM.stages() if r.heuristic}
    assert heuristic == {"generator_solver 'greedy'", "generator_solver 'fixed'",
                         "synchronizer 'eigen'", "synchronizer 'sdp'"}


# -- a third-party heuristic matcher and synchronizer (the examples) ------------------
class GreedyMatcher(Matcher):
    """Each row but the last to its cheapest column; the last row balances the columns."""

    name: ClassVar[str] = "greedy"
    capabilities: ClassVar[frozenset[str]] = frozenset({"heuristic"})

    def match(self, problem: MatchingProblem) -> Matching:
        problem.validate()
        C = np.asarray(problem.cost, dtype=float)
        q0, q1 = np.asarray(problem.sources.index), np.asarray(problem.targets.index)
        T = np.zeros(C.shape, dtype=np.int64)
        for i in range(C.shape[0] - 1):
            T[i, int(np.argmin(C[i]))] = q0[i]
        if C.shape[0]:
            T[-1] = q1 - T[:-1].sum(axis=0)
        return Matching(plan=T, objective=float((C * np.abs(T)).sum()), status="feasible",
                        solver="greedy")


class IdentitySynchronizer(Synchronizer):
    """Fixed frames as given, no rotation anywhere else."""

    name: ClassVar[str] = "identity"
    capabilities: ClassVar[frozenset[str]] = frozenset({"heuristic"})

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        problem.validate()
        C = np.asarray(problem.C)
        z = np.ones(C.shape[0], dtype=np.complex128)
        z[np.asarray(problem.fixed_index)] = np.asarray(problem.fixed_value)
        return Synchronization(z=z, objective=float(np.real(np.vdot(z, C @ z))),
                               status="feasible", solver="identity")


def test_heuristics_pass_without_optimality_and_fail_with_it() -> None:
    check_matcher(GreedyMatcher())
    with pytest.raises(ConformanceError, match=r"matcher 'greedy': objective .* is not optimal"):
        check_matcher(GreedyMatcher(), heuristic=False)
    check_synchronizer(IdentitySynchronizer())
    with pytest.raises(ConformanceError, match="synchronizer 'identity': rotations off by"):
        check_synchronizer(IdentitySynchronizer(), heuristic=False)


def test_a_heuristic_that_claims_optimal_is_checked() -> None:
    class Boastful(GreedyMatcher):
        name: ClassVar[str] = "boastful"

        def match(self, problem: MatchingProblem) -> Matching:
            return dataclasses.replace(super().match(problem), status="optimal")

    with pytest.raises(ConformanceError, match="it claims status 'optimal'"):
        check_matcher(Boastful())


def test_an_unknown_status_is_refused() -> None:
    class Vague(GreedyMatcher):
        def match(self, problem: MatchingProblem) -> Matching:
            return dataclasses.replace(super().match(problem), status="good enough")

    with pytest.raises(ConformanceError, match="status 'good enough'"):
        check_matcher(Vague())


def test_check_plugin_respects_the_heuristic_capability() -> None:
    class Plugin:
        def __init__(self, cls: type) -> None:
            self.cls = cls

        @hookimpl
        def polarinterp_register_stages(self):
            yield self.cls.record()

    counts = check_plugin(Plugin(GreedyMatcher))
    assert counts == {"backends": 0, "stages": 1, "meshes": 0, "numerical": 1}

    class Exact(GreedyMatcher):  # the same algorithm, claiming no heuristic
        name: ClassVar[str] = "not-so-exact"
        capabilities: ClassVar[frozenset[str]] = frozenset()

    with pytest.raises(ConformanceError, match="matcher 'not-so-exact': objective"):
        check_plugin(Plugin(Exact))


def test_check_plugin_reports_a_refused_plugin() -> None:
    class Typo:
        @hookimpl
        def polarinterp_register_stage(self):
            return []

    with pytest.raises(ConformanceError, match="unknown hook 'polarinterp_register_stage'"):
        check_plugin(Typo())


# -- each check catches a broken implementation -------------------------------------------------
class _Broken:
    """A built-in stage whose result is altered by ``alter(args, result) -> result``."""

    def __init__(self, kind: str, name: str, method: str, alter: Any, **attrs: Any) -> None:
        self._inner = _built(_PM.stage(kind, name), _PM)
        self.stage, self.name, self._method, self._alter = kind, f"broken-{name}", method, alter
        self.capabilities = attrs.get("capabilities", frozenset())
        setattr(self, method, self._call)

    def _call(self, *args: Any) -> Any:
        return self._alter(args, getattr(self._inner, self._method)(*args))


def _mid(a: Any) -> np.ndarray:
    return np.array(a, copy=True)


def _drop_index(args, res):
    vi = _mid(res.vertex_indices)
    k = vi.shape[0] // 2
    v = int(np.flatnonzero(vi[k])[0])
    vi[k, v] = 0
    return dataclasses.replace(res, vertex_indices=vi)


def _shift_psi_v(args, res):
    return dataclasses.replace(res, psi_v=np.asarray(res.psi_v) + 1e-3)


def _scale_middle(args, res):
    psi = _mid(res.psi_v)
    psi[1:-1] *= 1.01
    return dataclasses.replace(res, psi_v=psi)


def _wrong_end(args, res):
    idx = _mid(res.indices)
    if idx.size:
        idx[-1] += 1
    return dataclasses.replace(res, indices=idx)


def _break_loop(args, res):
    psi = _mid(res.psi_f)
    mesh = args[0]
    grp = np.asarray(mesh.face_group)
    big = int(np.argmax(np.bincount(grp)))
    psi[1, np.flatnonzero(grp == big)[0]] += 0.5
    return dataclasses.replace(res, psi_f=psi)


def _rotate_face(args, res):
    v = _mid(res.vectors)
    v[1, 3] *= np.exp(0.3j)
    return dataclasses.replace(res, vectors=v)


def _bad_magnitude_end(args, res):
    m = _mid(res.magnitudes)
    m[-1] *= 1.1
    return dataclasses.replace(res, magnitudes=m)


@pytest.mark.parametrize(("kind", "name", "method", "alter", "message"), [
    ("preprocessor", "polar", "decompose", _shift_psi_v, "ψ_v must have mean zero"),
    ("splatter", "geodesic", "splat", _drop_index, "breaks the index theorem"),
    ("boundary_optimizer", "exact", "optimize", _scale_middle, "Δ0 ψ != K − K̄"),
    ("generator_solver", "dp", "solve", _wrong_end, "rows 0 and n must be the prescribed ends"),
    ("detail_interpolator", "closed", "interpolate", _break_loop,
     "not constant along a boundary loop"),
    ("reconstructor", "tree", "reconstruct", _rotate_face, "disagree with the connection"),
    ("magnitude_interpolator", "log", "interpolate", _bad_magnitude_end, "ends not reproduced"),
])
def test_each_stage_check_catches_a_broken_invariant(kind, name, method, alter, message) -> None:
    with pytest.raises(ConformanceError, match=message):
        check_stage(_Broken(kind, name, method, alter))


def _block_dependent_rotation(args, res):
    # every frame turned by an angle that depends on how many frames were asked at once:
    # consistent with the connection (a global rotation per frame is free), not per frame
    v = np.asarray(res.vectors) * np.exp(0.01j * len(res.vectors))
    return dataclasses.replace(res, vectors=v)


def _times_by_index(args, res):
    # magnitudes at linspace(0, 1, m) instead of the times asked for: right for a whole
    # segment (times k/n), wrong for a block of frames
    from polarinterp.stages import MagnitudeProblem

    mesh, prob = args
    inner = _built(_PM.stage("magnitude_interpolator", "log"), _PM)
    m = len(prob.times)
    return inner.interpolate(mesh, MagnitudeProblem(np.linspace(0.0, 1.0, m), prob.start,
                                                    prob.end))  # fmt: skip


@pytest.mark.parametrize(("kind", "name", "method", "alter", "message"), [
    ("reconstructor", "tree", "reconstruct", _block_dependent_rotation,
     r"reconstructing frames .* alone differs"),
    ("magnitude_interpolator", "log", "interpolate", _times_by_index,
     r"magnitudes of times .* alone differ"),
])
def test_stage_checks_catch_what_breaks_block_calls(kind, name, method, alter, message) -> None:
    """The runner calls these per block of frames (streamed runs): the kit checks it."""
    with pytest.raises(ConformanceError, match=message):
        check_stage(_Broken(kind, name, method, alter))


def test_detail_check_catches_a_wrong_stream() -> None:
    from polarinterp.plugins.detail_interpolator import ClosedDetailInterpolator

    from polarinterp.stages.detail_interpolator import SequenceStream

    class Shifted(ClosedDetailInterpolator):
        name: ClassVar[str] = "shifted"

        def stream(self, mesh, problem):  # hands out the rows of the frame after
            seq = self.interpolate(mesh, problem)
            psi = np.asarray(seq.psi_f)
            return SequenceStream(dataclasses.replace(seq, psi_f=np.vstack([psi[1:], psi[-1:]])))

    with pytest.raises(ConformanceError, match=r"stream frames .* differ"):
        check_stage(Shifted())

    class Summary(ClosedDetailInterpolator):
        name: ClassVar[str] = "summary"

        def stream(self, mesh, problem):  # frames right, objective wrong
            seq = self.interpolate(mesh, problem)
            return SequenceStream(dataclasses.replace(seq, objective=seq.objective + 1.0))

    with pytest.raises(ConformanceError, match="stream's objective"):
        check_stage(Summary())


def test_boundary_optimizer_optimality_is_checked() -> None:
    """Potentials that honour every prescription of eq. 6 but are not the smoothest."""
    from polarinterp.plugins.boundary_optimizer import lap_pinv

    def feasible_but_rough(args, res):
        mesh = args[0]
        if not mesh.n_boundary_loops:
            return res
        K = np.array(res.curvature, copy=True)
        loop = mesh.boundary_loops[0]
        k = K.shape[0] // 2
        K[k, loop[0]] += 0.2  # the loop's sum is kept: still feasible
        K[k, loop[len(loop) // 2]] -= 0.2
        psi = np.array(res.psi_v, copy=True)
        psi[k] = lap_pinv(mesh, K[k] - mesh.angle_defect)
        obj = 0.5 * float((np.diff(psi, axis=0) ** 2).sum())
        return dataclasses.replace(res, psi_v=psi, curvature=K, objective=obj,
                                   status="feasible")

    broken = _Broken("boundary_optimizer", "exact", "optimize", feasible_but_rough)
    with pytest.raises(ConformanceError, match=r"objective .* is above the optimum"):
        check_stage(broken)
    broken.capabilities = frozenset({"heuristic"})  # a heuristic's feasible answer passes
    check_stage(broken)


def test_generator_reference_is_the_brute_force_optimum() -> None:
    from polarinterp.plugins.generator_solver import DPGeneratorSolver, GreedyGeneratorSolver

    mesh, prob = pipeline_case("torus").args("generator_solver")
    obj, seq, proven = generator_reference(mesh, prob)
    dp = DPGeneratorSolver({"changes": "free"}).solve(mesh, prob)  # eq. 7 itself
    assert proven and abs(dp.objective - obj) <= 1e-9 * max(1.0, obj)
    assert np.array_equal(dp.indices, seq) and dp.status == "optimal"
    greedy = GreedyGeneratorSolver({"changes": "free"}).solve(mesh, prob)
    assert greedy.objective >= obj - 1e-9


def test_generator_optimality_catches_worse_integers() -> None:
    def worse(args, res):
        mesh, prob = args
        if mesh.genus == 0:
            return res
        idx = np.array(res.indices, copy=True)
        idx[1:-1] += 1  # feasible integers, a worse objective
        from polarinterp.plugins.generator_solver import chain_terms

        ch = chain_terms(mesh, prob)
        return ch.result(prob.N, idx[1:-1].astype(float))

    with pytest.raises(ConformanceError, match="above the best integers found by brute force"):
        check_generator_solver(_Broken("generator_solver", "dp", "solve", worse))
    # the same answers from an implementation that says it is a heuristic pass
    check_generator_solver(_Broken("generator_solver", "dp", "solve", worse,
                                   capabilities=frozenset({"heuristic"})))


def test_detail_and_boundary_objectives_must_be_reported_truthfully() -> None:
    def lie(args, res):
        return dataclasses.replace(res, objective=0.5 * res.objective)

    with pytest.raises(ConformanceError, match="reported objective"):
        check_stage(_Broken("detail_interpolator", "closed", "interpolate", lie))
    with pytest.raises(ConformanceError, match="reported objective"):
        check_stage(_Broken("boundary_optimizer", "exact", "optimize", lie))


def test_preprocessor_catches_a_wrong_decomposition() -> None:
    def wrong(args, res):
        psi = np.array(res.psi_v, copy=True)
        psi[: psi.size // 2] += 1e-3
        psi -= psi[~args[0].ears].mean()
        return dataclasses.replace(res, psi_v=psi)

    with pytest.raises(ConformanceError, match=r"⋆1 d0 ψ_v \+ Hα \+ d1ᵀψ_f != θ"):
        check_stage(_Broken("preprocessor", "polar", "decompose", wrong))
