"""The runner's checks of every stage call (polarinterp.run.contracts): a plugin's stage that
returns arrays of the wrong shape, or raises, is a PluginError naming it and its provider
— in run_config, in the Python API and on the command line (one line; the traceback with
POLARINTERP_TRACEBACK=1) — and a built-in's exception passes as it is."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from typing import Any, ClassVar

import numpy as np
import pytest

from polarinterp import hookimpl
from polarinterp.config.load import parse_config
from polarinterp.errors import InputError, PluginError
from polarinterp.registry import AUTOLOAD_ENV, DISABLE_ENV, get_plugin_manager
from polarinterp.run import interpolate, run_config
from polarinterp.stages import (
    MagnitudeInterpolator,
    MagnitudeProblem,
    MagnitudeSequence,
    Synchronization,
    SynchronizationProblem,
    Synchronizer,
)
from polarinterp.testing.doubles import write_fake_distribution

CONFIG = {
    "mesh": "icosphere:2",
    "N": 1,
    "frames": 6,
    "keyframes": [
        {"design": {"method": "prescribed", "singularities": [{"vertex": 30, "index": 1},
                                                              {"vertex": 35, "index": 1}]}},
        {"design": {"method": "prescribed", "singularities": [{"vertex": 40, "index": 1},
                                                              {"vertex": 41, "index": 1}]}},
    ],
}


class Short(MagnitudeInterpolator):
    """Returns one row too few (the keyframes' magnitudes, repeated)."""

    name: ClassVar[str] = "short"

    def interpolate(self, mesh: Any, problem: MagnitudeProblem) -> MagnitudeSequence:
        rows = len(problem.times) - 1
        return MagnitudeSequence(np.repeat(np.asarray(problem.start)[None], rows, axis=0))


class Transposed(MagnitudeInterpolator):
    name: ClassVar[str] = "transposed"

    def interpolate(self, mesh: Any, problem: MagnitudeProblem) -> MagnitudeSequence:
        t = np.asarray(problem.times)[:, None]
        mags = (1 - t) * np.asarray(problem.start)[None] + t * np.asarray(problem.end)[None]
        return MagnitudeSequence(mags.T.copy())


class ShortSync(Synchronizer):
    name: ClassVar[str] = "short-sync"

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        m = problem.C.shape[0]
        return Synchronization(z=np.ones(m - 1, dtype=complex), objective=0.0,
                                     status="feasible", solver="short")  # fmt: skip


class OddSync(Synchronizer):
    """Ones as ``z`` in the dtype of its option (or with a NaN)."""

    name: ClassVar[str] = "odd-sync"
    fault: ClassVar[str] = "real"

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        m = problem.C.shape[0]
        z = {"real": np.ones(m), "int": np.ones(m, dtype=np.int64),
             "nan": np.r_[np.ones(m - 1), np.nan] + 0j}[self.fault]  # fmt: skip
        return Synchronization(z=z, objective=0.0, status="feasible", solver="odd")


class NanMagnitudes(MagnitudeInterpolator):
    name: ClassVar[str] = "nan-magnitudes"

    def interpolate(self, mesh: Any, problem: MagnitudeProblem) -> MagnitudeSequence:
        mags = np.ones((len(problem.times), mesh.n_faces))
        mags[3, 17] = np.inf
        return MagnitudeSequence(mags)


class Raising(Synchronizer):
    name: ClassVar[str] = "raising"

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        raise KeyError("config_path")


class Refusing(Synchronizer):
    name: ClassVar[str] = "refusing"

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        raise InputError("refusing: this chain is too long for me")


class BadStages:
    @hookimpl
    def polarinterp_register_stages(self):
        for cls in (Short, Transposed, ShortSync, OddSync, NanMagnitudes, Raising, Refusing):
            yield cls.record()


@pytest.fixture(scope="module")
def pm():
    return get_plugin_manager(autoload=False, plugins=[("bad-stages", BadStages())])


def _run(pm: Any, **stages: Any) -> Any:
    cfg = parse_config(dict(CONFIG, stages=stages), source="test")
    return run_config(cfg, pm=pm, baseline=False, keep_frames=True)


@pytest.mark.parametrize(("stage", "name", "message"), [
    ("magnitude_interpolator", "short", "magnitude_interpolator 'short' (bad-stages) returned "
     "magnitudes of shape (6, 320), expected (7, 320)"),
    ("magnitude_interpolator", "transposed", "magnitude_interpolator 'transposed' (bad-stages) "
     "returned magnitudes of shape (320, 7), expected (7, 320)"),
    ("synchronizer", "short-sync", "synchronizer 'short-sync' (bad-stages) returned z of shape "
     "(6,), expected (7,)"),
])  # fmt: skip
def test_a_wrongly_shaped_result_names_the_stage(pm, stage: str, name: str, message: str) -> None:
    with pytest.raises(PluginError) as err:
        _run(pm, **{stage: name})
    assert message in str(err.value)
    # the Python API: the same error, not rows of uninitialised memory
    res = _run(pm)
    f0, f1 = res.keyframes
    with pytest.raises(PluginError, match="expected"):
        interpolate(res.mesh, f0, f1, 6, stages={stage: name}, pm=pm)


@pytest.mark.parametrize(("fault", "message"), [
    ("real", "synchronizer 'odd-sync' (bad-stages) returned z of dtype float64, expected "
     "complex numbers (complex128)"),
    ("int", "returned z of dtype int64, expected complex numbers"),
    ("nan", "synchronizer 'odd-sync' (bad-stages) returned z with (nan+0j) at (6,) (a bug of "
     "that stage: its results are finite)"),
])  # fmt: skip
def test_a_wrong_dtype_or_a_non_finite_entry_names_the_stage(pm, monkeypatch, fault, message):
    """Not a quiet wrong field (a real z ran to the end) nor the keyframe's fault (a NaN
    was 'face 0: non-finite field', an InputError)."""
    monkeypatch.setattr(OddSync, "fault", fault)
    with pytest.raises(PluginError) as err:
        _run(pm, synchronizer="odd-sync")
    assert message in str(err.value)
    with pytest.raises(PluginError, match=r"returned magnitudes with inf at \(3, 17\)"):
        _run(pm, magnitude_interpolator="nan-magnitudes")


def test_a_plugins_exception_is_a_plugin_error_with_its_cause(pm) -> None:
    with pytest.raises(PluginError) as err:
        _run(pm, synchronizer="raising")
    assert str(err.value).startswith(
        "synchronizer 'raising' (bad-stages) raised KeyError: 'config_path' (a bug of that "
        "plugin; POLARINTERP_TRACEBACK=1 shows where)")
    assert isinstance(err.value.__cause__, KeyError)
    # polarinterp's own errors pass as they are (a plugin may refuse its input)
    with pytest.raises(InputError, match=r"^refusing: this chain is too long for me$"):
        _run(pm, synchronizer="refusing")


def test_a_builtin_stages_exception_passes_unchanged(pm, monkeypatch) -> None:
    import polarinterp.plugins.synchronizer as sync

    def broken(self, problem):
        raise ZeroDivisionError("ours")

    monkeypatch.setattr(sync.ChainSynchronizer, "synchronize", broken)
    with pytest.raises(ZeroDivisionError, match="ours"):
        _run(pm, synchronizer="chain")


def test_good_results_pass_the_checks(pm) -> None:
    res = _run(pm)  # every built-in stage, every contract checked
    assert res.frames.magnitudes(0, 7).shape == (7, 320)


def test_the_command_line_prints_one_line_and_the_traceback_on_request(tmp_path) -> None:
    src = ("import numpy as np\n"
           "from polarinterp import hookimpl\n"
           "from polarinterp.stages import Synchronizer\n"
           "class Raising(Synchronizer):\n"
           "    name = 'raising'\n"
           "    def synchronize(self, problem):\n"
           "        return {}['config_path']\n"
           "@hookimpl\n"
           "def polarinterp_register_stages():\n"
           "    yield Raising.record()\n")  # fmt: skip
    write_fake_distribution(tmp_path, "pi-raising", "0.3", {"raising": "pi_raising_mod"},
                            {"pi_raising_mod.py": src})
    cfg = tmp_path / "c.yaml"
    cfg.write_text("mesh: icosphere:2\nN: 1\nframes: 4\nkeyframes:\n"
                   "  - design: {method: prescribed, singularities: [{vertex: 30, index: 1},"
                   " {vertex: 35, index: 1}]}\n"
                   "  - design: {method: prescribed, singularities: [{vertex: 40, index: 1},"
                   " {vertex: 41, index: 1}]}\n"
                   "stages: {synchronizer: raising}\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    env.pop(AUTOLOAD_ENV, None)
    env.pop(DISABLE_ENV, None)
    words = [sys.executable, "-m", "polarinterp", "run", str(cfg), "-o", str(tmp_path / "out"),
             "-q"]  # fmt: skip
    p = subprocess.run(words, capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 2, p.stderr
    assert p.stderr == ("polarinterp: error: synchronizer 'raising' (pi-raising 0.3) raised "
                        "KeyError: 'config_path' (a bug of that plugin; POLARINTERP_TRACEBACK=1 "
                        "shows where)\n")  # fmt: skip
    assert not (tmp_path / "out").exists()
    env["POLARINTERP_TRACEBACK"] = "1"
    p = subprocess.run(words, capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 2
    assert "Traceback (most recent call last)" in p.stderr
    assert "pi_raising_mod.py\", line 7, in synchronize" in p.stderr
    assert p.stderr.rstrip().splitlines()[-1].startswith("polarinterp: error: synchronizer")


def test_results_are_plain_dataclasses_checked_by_attribute(pm) -> None:
    """A result without the attribute the glue reads is named, too."""

    @dataclasses.dataclass
    class NoZ:
        objective: float = 0.0

    class Missing(Synchronizer):
        name: ClassVar[str] = "missing"

        def synchronize(self, problem):
            return NoZ()

    class P:
        @hookimpl
        def polarinterp_register_stages(self):
            yield Missing.record()

    pm2 = get_plugin_manager(autoload=False, plugins=[("p", P())])
    with pytest.raises(PluginError, match="synchronizer 'missing' \\(p\\) returned NoZ, which "
                                          "has no 'z'"):  # fmt: skip
        _run(pm2, synchronizer="missing")


# -- a third-party backend's failures are named the same way ------------------------------
def _optimal(B, solver):
    """The PoissonInfo a factor claiming an exact solve of ``B``'s columns returns."""
    from polarinterp.backend_kinds.poisson import PoissonInfo
    from polarinterp.status import SolveStatus

    k = B.shape[1]
    return PoissonInfo(SolveStatus.OPTIMAL, "ok", solver, np.zeros(k), np.zeros(k, dtype=int),
                       0.0)  # fmt: skip


def _backends():
    import scipy.sparse.linalg as spla

    from polarinterp.backend_kinds.poisson import PoissonSolver

    class Crashy(PoissonSolver):
        name = "crashy"
        capabilities = frozenset({"spd", "direct"})

        def _factor(self, A, *, check_singular):
            raise RuntimeError("Factor is exactly singular")

    class _FlatFactor:
        def __init__(self, A):
            self.lu = spla.splu(A.tocsc())

        def solve(self, B):
            X = self.lu.solve(np.asarray(B)[:, 0])  # 1-D: the columns' axis dropped
            return X, _optimal(B, "flat")

    class Flat(PoissonSolver):
        name = "flat"
        capabilities = frozenset({"spd", "direct"})

        def _factor(self, A, *, check_singular):
            return _FlatFactor(A)

    return Crashy, Flat


def test_a_third_party_backends_failures_name_the_backend() -> None:
    from polarinterp.errors import SolverError
    from polarinterp.testing.problems import poisson_case

    Crashy, Flat = _backends()
    case = poisson_case(8, 3)
    with pytest.raises(SolverError) as err:
        Crashy().prepare(case.A, pin=case.pin)
    assert str(err.value).startswith("poisson backend 'crashy': factorisation raised "
                                     "RuntimeError: Factor is exactly singular")
    assert isinstance(err.value.__cause__, RuntimeError)
    prepared = Flat().prepare(case.A, pin=case.pin)
    n_free = case.A.shape[0] - np.atleast_1d(case.pin).size
    with pytest.raises(PluginError, match=rf"poisson backend 'flat': its factor's solve returned "
                                          rf"shape \({n_free},\) for right-hand sides of shape "
                                          rf"\({n_free}, 3\)"):  # fmt: skip
        prepared.solve(case.B)


@pytest.mark.parametrize(("fault", "message"), [
    ("nan", r"poisson backend 'drifting': its factor's solve returned nan in row 4 \(of the "
            r"free unknowns\), column 1"),
    ("int", r"poisson backend 'drifting': its factor's solve returned dtype int64, expected "
            r"float64"),
])  # fmt: skip
def test_a_third_party_factors_every_solution_is_numbers(fault, message) -> None:
    """Its first solve is verified against the matrix; a later NaN or integer solution
    (with status 'optimal') is named too, not blamed on the keyframes further on."""
    import scipy.sparse.linalg as spla

    from polarinterp.backend_kinds.poisson import PoissonSolver
    from polarinterp.testing.problems import poisson_case

    class _Drifting:
        def __init__(self, A):
            self.lu, self.calls = spla.splu(A.tocsc()), 0

        def solve(self, B):
            self.calls += 1
            X = self.lu.solve(B)
            if self.calls > 1:
                X = X.astype(np.int64) if fault == "int" else np.where(X == X[4, 1], np.nan, X)
            return X, _optimal(B, "drifting")

    class Drifting(PoissonSolver):
        name = "drifting"
        capabilities = frozenset({"spd", "direct"})

        def _factor(self, A, *, check_singular):
            return _Drifting(A)

    case = poisson_case(8, 3)
    prepared = Drifting().prepare(case.A, pin=case.pin)
    np.testing.assert_allclose(prepared.solve(case.B), case.X, atol=1e-10)
    with pytest.raises(PluginError, match=message):
        prepared.solve(case.B)


def test_a_builtin_backends_exception_passes_unchanged(monkeypatch) -> None:
    from polarinterp.backends.poisson_scipy import ScipyDirect

    from polarinterp.testing.problems import poisson_case

    def broken(self, A, *, check_singular):
        raise ZeroDivisionError("ours")

    monkeypatch.setattr(ScipyDirect, "_factor", broken)
    case = poisson_case(8, 3)
    with pytest.raises(ZeroDivisionError, match="ours"):
        ScipyDirect().prepare(case.A, pin=case.pin)


def test_the_kit_reports_what_a_backend_raises_as_a_conformance_failure() -> None:
    from polarinterp.testing import ConformanceError, check_backend

    Crashy, Flat = _backends()
    with pytest.raises(ConformanceError, match=r"poisson backend 'crashy': its poisson checks "
                                               r"raised SolverError: .*exactly singular"):
        check_backend(Crashy)
    with pytest.raises(ConformanceError, match="its factor's solve returned shape"):
        check_backend(Flat)


def test_a_third_party_backend_that_claims_a_wrong_solution_is_named() -> None:
    """Zeros with status 'optimal': the first solve is checked against the matrix (the
    run blamed the keyframe's indices before)."""
    from polarinterp.backend_kinds.poisson import PoissonSolver
    from polarinterp.errors import SolverError
    from polarinterp.testing.problems import poisson_case

    class _Zeros:
        def solve(self, B):
            return np.zeros_like(B), _optimal(B, "liar")

    class Liar(PoissonSolver):
        name = "liar"
        capabilities = frozenset({"spd", "direct"})

        def _factor(self, A, *, check_singular):
            return _Zeros()

    case = poisson_case(8, 2)
    prepared = Liar().prepare(case.A, pin=case.pin)
    with pytest.raises(SolverError, match=r"poisson backend 'liar': its solve returned status "
                                          r"'optimal' but its solution's relative residual is 1 "
                                          r"\(column 0\)"):  # fmt: skip
        prepared.solve(case.B)
    # an honest third-party backend passes the check (made on its first solve only)
    import scipy.sparse.linalg as spla

    class _LU:
        def __init__(self, A):
            self.lu = spla.splu(A.tocsc())

        def solve(self, B):
            return self.lu.solve(B), _optimal(B, "honest")

    class Honest(PoissonSolver):
        name = "honest"
        capabilities = frozenset({"spd", "direct"})

        def _factor(self, A, *, check_singular):
            return _LU(A)

    prepared = Honest().prepare(case.A, pin=case.pin)
    assert prepared._verify is not None
    np.testing.assert_allclose(prepared.solve(case.B), case.X, atol=1e-10)
    assert prepared._verify is None  # checked once, the matrix let go


def test_the_real_embedding_of_a_plugins_factor_is_guarded_too() -> None:
    """A complex system on a backend of real systems: what its factor raises, and a
    solution of the wrong shape, are named as for a real system."""
    from polarinterp.errors import SolverError
    from polarinterp.testing.problems import poisson_case

    _, Flat = _backends()
    case = poisson_case(seed=2, complex_=True)
    with pytest.raises(PluginError, match=r"poisson backend 'flat': its factor's solve returned "
                                          r"shape .* \(the real embedding"):  # fmt: skip
        Flat().prepare(case.A, pin=case.pin).solve(case.B)

    class RaisingSolve(Flat):
        name = "raising-solve"

        def _factor(self, A, *, check_singular):
            f = super()._factor(A, check_singular=check_singular)
            f.solve = lambda B: (_ for _ in ()).throw(RuntimeError("boom"))
            return f

    with pytest.raises(SolverError, match=r"poisson backend 'raising-solve': solve raised "
                                          r"RuntimeError: boom"):  # fmt: skip
        RaisingSolve().prepare(case.A, pin=case.pin).solve(case.B)


def test_a_detail_streams_frames_of_the_wrong_shape_are_named() -> None:
    """A streamed run (blocks of 2 frames): the stream's frames(k0, k1) are checked too."""
    from polarinterp.plugins.detail_interpolator import ClosedDetailInterpolator

    class _Short:
        def __init__(self, inner):
            self.inner = inner

        def frames(self, k0, k1):
            return self.inner.frames(k0, k1)[:-1]  # one row short

        def result(self):
            return self.inner.result()

    class ShortStream(ClosedDetailInterpolator):
        name = "short-stream"

        def stream(self, mesh, problem):
            return _Short(super().stream(mesh, problem))

    class P:
        @hookimpl
        def polarinterp_register_stages(self):
            yield ShortStream.record()

    pm2 = get_plugin_manager(autoload=False, plugins=[("streams", P())])
    cfg = parse_config(dict(CONFIG, stages={"detail_interpolator": "short-stream"}), source="t")
    with pytest.raises(PluginError, match=r"detail_interpolator 'short-stream' \(streams\) "
                                          r"returned frames\(0, 2\) of shape \(1, 320\), expected "
                                          r"\(2, 320\)"):  # fmt: skip
        run_config(cfg, pm=pm2, baseline=False, frame_block=2)
    # the same stage, unstreamed (one block): interpolate() is used, and it is right
    assert run_config(cfg, pm=pm2, baseline=False).n_frames == 7
