"""Solver limits reach the user: the right status, a warning line, or a failed stage."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from polarinterp.backends.sdp_cvxpy import SCSSDP, ClarabelSDP
from polarinterp.plugins.synchronizer import SDPSynchronizer

from polarinterp.backend_kinds.sdp import SDPResult
from polarinterp.cli import main
from polarinterp.errors import ConfigError, SolverError
from polarinterp.stages.synchronizer import SynchronizationProblem
from polarinterp.status import SolveStatus, check_relaxation
from polarinterp.testing.problems import sync_case

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def case():
    return sync_case(m=12, n_faces=30, seed=0)


@pytest.mark.parametrize(
    ("backend", "options", "status", "raw"),
    [
        (SCSSDP, {"max_iters": 1}, SolveStatus.ITERATION_LIMIT, "reached max_iters"),
        (SCSSDP, {"time_limit": 1e-9}, SolveStatus.TIME_LIMIT, "reached time_limit"),
        (ClarabelSDP, {"max_iters": 1}, SolveStatus.ITERATION_LIMIT, "max_iter 1 reached"),
        (ClarabelSDP, {"time_limit": 1e-9}, SolveStatus.TIME_LIMIT, "time_limit 1e-09 s"),
    ],
)
def test_limits_map_to_their_status(case, backend, options, status, raw) -> None:
    if not backend.available():
        pytest.skip(backend.unavailable_message())
    res = backend(options).solve(case.C, fixed=case.fixed)
    assert res.status is status
    assert raw in res.raw_status


def _problem(case) -> SynchronizationProblem:
    idx = np.array(sorted(case.fixed), dtype=np.int64)
    return SynchronizationProblem(
        np.asarray(case.C), idx, np.array([case.fixed[int(i)] for i in idx])
    )


def test_meaningless_certificate_fails_the_stage_unless_accepted(case) -> None:
    scs = SCSSDP({"max_iters": 1})
    with pytest.raises(SolverError, match=r"status 'iteration_limit'.*accept_inaccurate: true"):
        SDPSynchronizer({}, {"sdp": scs}).synchronize(_problem(case))
    out = SDPSynchronizer({"accept_inaccurate": True}, {"sdp": scs}).synchronize(_problem(case))
    assert out.status == "iteration_limit" and np.allclose(np.abs(out.z), 1)
    with pytest.raises(ConfigError, match=r"accept_inaccurate"):
        SDPSynchronizer({"accept_inaccurate": "yes"}, {"sdp": scs})


def test_check_relaxation_rules() -> None:
    def res(status: SolveStatus) -> SDPResult:
        return SDPResult(status=status, X=None, objective=0.0, raw_status="x", rounded=None,
                         solver="s")

    check_relaxation(res(SolveStatus.OPTIMAL), bound=10.0, value=1.0, what="w")  # not tight: ok
    check_relaxation(res(SolveStatus.OPTIMAL_INACCURATE), bound=100.0 + 1e-3, value=100.0,
                     what="w")
    with pytest.raises(SolverError, match=r"no certificate"):
        check_relaxation(res(SolveStatus.TIME_LIMIT), bound=200.0, value=100.0, what="w")
    with pytest.raises(SolverError, match=r"non-optimal result is not used"):
        check_relaxation(res(SolveStatus.INFEASIBLE), bound=1.0, value=1.0, what="w",
                         accept_inaccurate=True)


CFG = (
    "mesh: icosphere:2\nN: 4\nframes: 6\nkeyframes:\n"
    "  - design: {method: smoothest}\n"
    "  - design: {method: smoothest, constraints: [{face: 0, angle: 0.5}]}\n"
    "stages:\n  synchronizer: {name: sdp, backend: scs, backend_options: {max_iters: 1}"
)


def test_run_fails_or_warns_on_a_limited_solver(tmp_path: Path, capsys) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CFG + "}\n")
    assert main(["run", str(cfg), "-o", str(tmp_path / "a"), "-q"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "no certificate" in err[0]
    assert not (tmp_path / "a").exists()
    cfg.write_text(CFG + ", options: {accept_inaccurate: true}}\n")
    assert main(["run", str(cfg), "-o", str(tmp_path / "b"), "-q"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("polarinterp: warning: segment 0 (frames 0-6)")
    assert "synchronizer 'sdp' ended with solver status 'iteration_limit'" in err[0]
    rep = json.loads((tmp_path / "b" / "report.json").read_text())
    assert rep["warnings"] == [err[0][len("polarinterp: warning: "):]]
    assert rep["statuses"][0]["synchronizer"]["status"] == "iteration_limit"


def test_optimal_runs_have_no_warnings(tmp_path: Path, capsys) -> None:
    assert main(["run", "--example", "-o", str(tmp_path / "o"), "-q"]) == 0
    assert capsys.readouterr().err == ""
    assert json.loads((tmp_path / "o" / "report.json").read_text())["warnings"] == []


BIG = 10**30


@pytest.mark.parametrize("options, key", [
    ({"stages": {"synchronizer": {"name": "sdp", "backend": "scs",
                                  "backend_options": {"max_iters": BIG}}}}, "max_iters"),
    ({"stages": {"synchronizer": {"name": "sdp", "backend": "clarabel",
                                  "backend_options": {"max_iters": 2**63 - 1}}}}, "max_iters"),
    ({"backends": {"geodesic": {"name": "edge-flip", "options": {"max_iterations": BIG}}}},
     "max_iterations"),
    ({"backends": {"geodesic": {"name": "heat", "options": {"t_coef": float("inf")}}}}, "t_coef"),
    ({"backends": {"geodesic": {"name": "heat-native", "options": {"t_coef": 1e300}}}},
     "t_coef"),
    ({"backends": {"lp": {"name": "highs-lp", "options": {"threads": BIG}}}}, "threads"),
])  # fmt: skip
def test_option_values_a_solver_library_cannot_take_are_refused(tmp_path, capsys, options,
                                                                key) -> None:  # fmt: skip
    """They passed validate and then crashed in native code (OverflowError, TypeError,
    'checkFinite() failure') with a traceback."""
    import yaml

    cfg = {"mesh": "icosphere:1", "N": 4, "frames": 2,
           "keyframes": [{"design": {"method": "smoothest"}},
                         {"design": {"method": "smoothest",
                                     "constraints": [{"face": 0, "angle": 1.0}]}}],
           **options}  # fmt: skip
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and key in err and "Traceback" not in err


def test_a_study_timeout_select_cannot_take_is_refused(tmp_path, capsys) -> None:
    import yaml

    base = {"mesh": "icosphere:1", "N": 4, "frames": 2,
            "keyframes": [{"design": {"method": "smoothest"}}] * 2}  # fmt: skip
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"base": base, "axes": {"frames": [2]},
                                    "timeout_s": float("inf")}))  # fmt: skip
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "timeout_s" in err and "Traceback" not in err
