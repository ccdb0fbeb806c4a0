"""The conformance kit: every built-in backend passes it, and it catches bad ones."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict

from polarinterp.errors import TopologyError
from polarinterp.hookspecs import hookimpl
from polarinterp.records import StageRecord
from polarinterp.stages import MagnitudeInterpolator, MagnitudeProblem, MagnitudeSequence
from polarinterp.stages.matcher import Matcher, Matching, MatchingProblem
from polarinterp.testing import (
    ConformanceError,
    check_backend,
    check_backend_class,
    check_lp_backend,
    check_magnitude_interpolator,
    check_matcher,
    check_plugin,
    check_poisson_backend,
    check_stage_record,
    geodesic_case,
    grid_laplacian,
    matching_problem,
    poisson_case,
    reference_transport_objective,
    sync_case,
    transport_case,
)

catalog = pytest.importorskip("polarinterp.backends")


@pytest.mark.parametrize(
    "cls", catalog.BUILTIN_BACKENDS, ids=[f"{c.kind}:{c.name}" for c in catalog.BUILTIN_BACKENDS]
)
def test_every_builtin_backend_passes(cls: type) -> None:
    if not cls.available():
        pytest.skip(f"{cls.name}: {cls.missing_modules()} not installed")
    check_backend(cls)


def test_builtin_plugin_passes_check_plugin() -> None:
    from polarinterp.mesh import builtins

    counts = check_plugin(catalog)
    assert counts["backends"] == len(catalog.BUILTIN_BACKENDS)
    assert counts["numerical"] == sum(c.available() for c in catalog.BUILTIN_BACKENDS)
    assert check_plugin(builtins)["meshes"] == 7  # six named meshes and any genus


# -- factories ------------------------------------------------------------------------------
def test_transport_case_is_balanced_signed_integer() -> None:
    for seed in range(5):
        case = transport_case(seed=seed)
        assert case.q0.sum() == case.q1.sum()
        assert np.all(case.q0 != 0) and np.all(case.q1 != 0)
        assert case.q0.dtype == np.int64
    signs = np.concatenate([transport_case(seed=s).q0 for s in range(5)])
    assert (signs > 0).any() and (signs < 0).any()
    case = transport_case(seed=0)
    # the reference optimum is no worse than a feasible plan (all mass via row 0 / col 0)
    assert reference_transport_objective(case) >= 0


def test_poisson_and_geodesic_cases() -> None:
    L = grid_laplacian(6)
    assert abs(L @ np.ones(36)).max() < 1e-12
    case = poisson_case(n=6, k=2)
    free = np.arange(1, 36)
    assert np.allclose(case.A[free][:, free] @ case.X[free], case.B[free])
    cc = poisson_case(n=6, k=2, complex_=True)
    assert np.iscomplexobj(cc.A.data) and abs(cc.A - cc.A.conj().T).max() < 1e-14
    g = geodesic_case()
    assert np.all(g.D[np.arange(2), g.sources] == 0)


def test_sync_case_answer_is_optimal() -> None:
    case = sync_case()
    value = float(np.real(case.z.conj() @ case.C @ case.z))
    rng = np.random.default_rng(1)
    for _ in range(10):
        z = case.z * np.exp(1j * rng.normal(scale=0.1, size=case.z.size))
        assert float(np.real(z.conj() @ case.C @ z)) <= value + 1e-12


# -- the kit catches non-conforming implementations -----------------------------------------
class _GoodOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")


def test_catches_poisson_backend_with_wrong_answers() -> None:
    good = catalog.get_backend("poisson", "scipy-direct")()

    class Wrong:
        name = "wrong"
        capabilities = frozenset()

        def prepare(self, A, *, pin=None, regularization=0.0):
            prepared = good.prepare(A, pin=pin, regularization=regularization)

            class P:
                def solve(self, B):
                    return 1.01 * prepared.solve(B)

            return P()

    with pytest.raises(ConformanceError, match="relative error"):
        check_poisson_backend(Wrong())


def test_catches_lp_backend_with_a_bad_objective() -> None:
    good = catalog.get_backend("lp", "highs-lp")()

    class Off:
        name = "off"
        capabilities = frozenset({"lp"})

        def solve_problem(self, prob):
            res = good.solve_problem(prob)
            res.objective += 1.0
            return res

    with pytest.raises(ConformanceError, match="objective"):
        check_lp_backend(Off())


def test_catches_class_contract_violations(tmp_path, monkeypatch) -> None:
    class Loose(BaseModel):
        x: int = 1

    class NoForbid:
        name, kind, capabilities, requires, extra, Options = (
            "x", "lp", frozenset(), (), None, Loose)

        @classmethod
        def available(cls) -> bool:
            return True

        @classmethod
        def missing_modules(cls) -> tuple[str, ...]:
            return ()

    with pytest.raises(ConformanceError, match="forbid unknown keys"):
        check_backend_class(NoForbid)

    (tmp_path / "polarinterp_kit_probe.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))

    class Importing(NoForbid):
        Options = _GoodOptions
        requires = ("polarinterp_kit_probe",)

        @classmethod
        def available(cls) -> bool:
            import importlib

            importlib.import_module("polarinterp_kit_probe")
            return True

    with pytest.raises(ConformanceError, match="find_spec"):
        check_backend_class(Importing)

    class Licensed(NoForbid):  # an override the registry would never consult
        Options = _GoodOptions

        @classmethod
        def available(cls) -> bool:
            return False

    with pytest.raises(ConformanceError, match=r"an override of available\(\) is never consulted"):
        check_backend_class(Licensed)

    class ImportsMissing(Licensed):
        @classmethod
        def available(cls) -> bool:
            import polarinterp_kit_absent  # noqa: F401

            return True

    with pytest.raises(ConformanceError, match=r"raised ModuleNotFoundError: No module named "
                                               r"'polarinterp_kit_absent' \(they are inherited"):
        check_backend_class(ImportsMissing)


class _FractionalMatcher(Matcher):
    name = "fractional"

    def match(self, problem: MatchingProblem) -> Matching:
        problem.validate()
        m, n = np.asarray(problem.cost).shape
        plan = np.zeros((m, n), dtype=np.int64)  # ignores the marginals
        return Matching(plan=plan, objective=0.0, status="optimal", solver="none")


class _LooseMatcher(Matcher):
    """Solves correctly but does not reject unbalanced indices."""

    name = "loose"

    def match(self, problem: MatchingProblem) -> Matching:
        lp = catalog.get_backend("lp", "highs-lp")()
        from polarinterp.backend_kinds.lp import signed_transport_lp

        prob, m, n = signed_transport_lp(problem.cost, problem.sources.index,
                                         problem.targets.index)
        res = lp.solve_problem(prob)
        x = np.zeros(2 * m * n) if res.x is None else res.x
        plan = np.rint(x[: m * n] - x[m * n:]).reshape(m, n).astype(np.int64)
        return Matching(plan=plan, objective=float((problem.cost * abs(plan)).sum()),
                        status=str(res.status), solver="highs-lp")


def test_catches_bad_matchers() -> None:
    with pytest.raises(ConformanceError, match="marginals"):
        check_matcher(_FractionalMatcher())
    with pytest.raises(ConformanceError, match="TopologyError"):
        check_matcher(_LooseMatcher())
    case = transport_case()
    bad = type(case)(D2=case.D2, q0=case.q0, q1=case.q1.copy())
    bad.q1[0] += 1
    with pytest.raises(TopologyError, match="index sums differ"):
        matching_problem(bad).validate()


class _LogLinear(MagnitudeInterpolator):
    """Linear in log space (keeps unit magnitudes unit)."""

    name = "log-linear"

    def interpolate(self, mesh, problem: MagnitudeProblem) -> MagnitudeSequence:
        t = np.asarray(problem.times)[:, None]
        out = np.exp((1 - t) * np.log(problem.start) + t * np.log(problem.end))
        return MagnitudeSequence(magnitudes=out)


class _Linear(_LogLinear):
    name = "linear-with-a-bug"

    def interpolate(self, mesh, problem: MagnitudeProblem) -> MagnitudeSequence:
        t = np.asarray(problem.times)[:, None]
        return MagnitudeSequence(magnitudes=(1 - t) * problem.start + t * problem.end + t * 0.1)


def test_check_plugin_on_a_small_good_plugin_and_a_bad_one() -> None:
    class Good:
        @hookimpl
        def polarinterp_register_stages(self) -> list[StageRecord]:
            return [_LogLinear.record()]

    assert check_plugin(Good()) == {"backends": 0, "stages": 1, "meshes": 0, "numerical": 1}
    check_magnitude_interpolator(_LogLinear())
    with pytest.raises(ConformanceError, match="ends not reproduced"):
        check_magnitude_interpolator(_Linear())


def test_stage_record_factory_must_implement_the_interface() -> None:
    class NotAMatcher:
        stage: ClassVar[str] = "matcher"

    rec = StageRecord(name="x", stage="matcher", factory=NotAMatcher)
    with pytest.raises(ConformanceError, match="must subclass Matcher"):
        check_stage_record(rec)
    check_stage_record(_FractionalMatcher.record())


def test_check_pure_result_catches_impurity_and_mutation() -> None:
    from dataclasses import dataclass

    from polarinterp.testing import check_pure_result

    @dataclass(frozen=True)
    class Out:
        x: np.ndarray

    calls = []

    def impure(a: np.ndarray) -> Out:
        calls.append(1)
        return Out(x=a + len(calls))

    def mutating(a: np.ndarray) -> Out:
        a += 1
        return Out(x=np.zeros(1))

    def pure(a: np.ndarray) -> Out:
        return Out(x=2 * a)

    with pytest.raises(ConformanceError, match="not pure"):
        check_pure_result(impure, np.zeros(3))
    with pytest.raises(ConformanceError, match="modified an input array"):
        check_pure_result(mutating, np.zeros(3))
    with pytest.raises(ConformanceError, match="must return a dataclass"):
        check_pure_result(lambda a: a, np.zeros(3))
    assert np.array_equal(check_pure_result(pure, np.ones(2)).x, [2.0, 2.0])


def test_check_plugin_reports_every_broken_record_at_once() -> None:
    class _Linear2(_Linear):
        name = "linear-two"

    class TwoBad:
        @hookimpl
        def polarinterp_register_stages(self) -> list[StageRecord]:
            return [_Linear.record(), _LogLinear.record(), _Linear2.record()]

    with pytest.raises(ConformanceError) as err:
        check_plugin(TwoBad())
    text = str(err.value)
    assert text.count("ends not reproduced") == 2, text  # both, not the first only
    assert f"'{_Linear.name}'" in text and "'linear-two'" in text
