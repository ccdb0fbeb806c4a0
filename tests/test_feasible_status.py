"""``feasible``: a valid answer without a proof of optimality, where solvers and stages say so.

LP backends at a limit with a feasible point; generator solvers (greedy is a heuristic,
dp proves its optimum by a box argument); relaxation-based synchronizers.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from polarinterp.backend_kinds.lp import LinearProgram, LPProblem, LPResult, signed_transport_lp
from polarinterp.errors import SolverError
from polarinterp.status import RESULT_STATUSES, SolveStatus, require_optimal
from polarinterp.testing import generator_reference, pipeline_case, transport_case

pytest.importorskip("polarinterp.plugins")


def test_feasible_is_a_status_and_require_optimal_refuses_it() -> None:
    assert SolveStatus("feasible") is SolveStatus.FEASIBLE
    assert RESULT_STATUSES == {"optimal", "optimal_inaccurate", "feasible"}
    res = LPResult(SolveStatus.FEASIBLE, np.zeros(1), 0.0, "kTimeLimit", "x", 0.0)
    with pytest.raises(SolverError, match="status 'feasible'"):
        require_optimal(res, "test")
    assert require_optimal(res, "test", allow_feasible=True) is res


class _StoppedEarly(LinearProgram):
    """Answers every problem with HiGHS's optimum (or a perturbed point) at a 'limit'."""

    name: ClassVar[str] = "stopped-early"
    capabilities: ClassVar[frozenset[str]] = frozenset({"lp"})
    perturb: float = 0.0

    def _solve(self, prob: LPProblem) -> LPResult:
        from scipy.optimize import linprog

        r = linprog(prob.c, A_eq=prob.A_eq, b_eq=prob.b_eq,
                    bounds=np.column_stack([prob.lb, prob.ub]), method="highs")
        x = r.x.copy()
        x[0] += self.perturb
        return LPResult(SolveStatus.TIME_LIMIT, x, float("nan"), "time limit", self.name, 0.0)


def test_an_lp_stopped_at_a_limit_with_a_feasible_point_is_feasible() -> None:
    case = transport_case(seed=1)
    prob, _, _ = signed_transport_lp(case.D2, case.q0, case.q1)
    res = _StoppedEarly().solve_problem(prob)
    assert res.status is SolveStatus.FEASIBLE and res.raw_status == "time limit"
    assert res.objective == pytest.approx(float(prob.c @ res.x))
    bad = _StoppedEarly()
    bad.perturb = 0.1  # violates an equality
    assert bad.solve_problem(prob).status is SolveStatus.TIME_LIMIT


def test_lp_violation_counts_rows_bounds_and_integrality() -> None:
    prob = LPProblem.build([1.0, 1.0], A_eq=[[1.0, 1.0]], b_eq=[2.0], A_ub=[[1.0, 0.0]],
                           b_ub=[1.5], lb=0.0, ub=[np.inf, 1.0], integrality=[True, False])
    assert prob.violation([1.0, 1.0]) == 0.0
    assert prob.violation([1.2, 0.8]) == pytest.approx(0.2)  # integrality of x0
    assert prob.violation([2.0, 0.0]) == pytest.approx(0.5 / 2.5)  # x0 <= 1.5
    assert prob.violation([1.0, 1.5]) > 0.2  # the bound and the equality
    assert prob.violation([1.0]) == np.inf


def _synthetic(seed: int, n: int = 4):
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics.connection import exact_connection
    from polarinterp.stages import GeneratorProblem

    mesh = TriMesh.builtin("torus:16")
    rng = np.random.default_rng(seed)
    psi = np.cumsum(rng.normal(scale=0.5, size=(n + 1, mesh.n_vertices)), axis=0)
    ends = rng.integers(-3, 4, size=(2, 2))
    prob = GeneratorProblem(N=int(rng.integers(1, 5)), times=np.arange(n + 1) / n,
                            theta_exact=exact_connection(mesh, psi),
                            indices_start=ends[0].astype(np.int64),
                            indices_end=ends[1].astype(np.int64))
    return mesh, prob


@pytest.mark.parametrize("seed", range(6))
def test_generator_statuses_are_truthful(seed: int) -> None:
    """``optimal`` only when it is the brute-force optimum; greedy is feasible otherwise."""
    from polarinterp.plugins.generator_solver import (
        DPGeneratorSolver,
        FixedGeneratorSolver,
        GreedyGeneratorSolver,
    )

    mesh, prob = _synthetic(seed)
    best, _, proven = generator_reference(mesh, prob, radius=2)
    for solver in (DPGeneratorSolver(), GreedyGeneratorSolver(), FixedGeneratorSolver()):
        res = solver.solve(mesh, prob)
        assert res.status in ("optimal", "feasible")
        if res.status == "optimal":
            assert res.objective <= best + 1e-9 * max(1.0, best), solver.name
        if res.objective > best + 1e-6 * max(1.0, best) and proven:
            assert res.status == "feasible", solver.name
        if solver.name != "dp":  # no certificate but the relaxation's
            tight = res.objective <= res.relaxed_objective + 1e-9 * max(1.0, res.relaxed_objective)
            assert (res.status == "optimal") == tight


def test_dp_proves_its_optimum_on_the_pipeline_torus() -> None:
    from polarinterp.plugins.generator_solver import DPGeneratorSolver, GreedyGeneratorSolver

    mesh, prob = pipeline_case("torus").args("generator_solver")
    dp = DPGeneratorSolver({"changes": "free"}).solve(mesh, prob)  # eq. 7 itself
    assert dp.status == "optimal" and dp.objective > dp.relaxed_objective  # not by the relaxation
    greedy = GreedyGeneratorSolver({"changes": "free"}).solve(mesh, prob)
    assert greedy.status == ("optimal" if greedy.objective <= greedy.relaxed_objective + 1e-9
                             else "feasible")


def test_genus_zero_and_a_contract_default() -> None:
    from polarinterp.stages import GeneratorSequence

    seq = GeneratorSequence(alpha=np.zeros((2, 0)), indices=np.zeros((2, 0), np.int64),
                            objective=0.0)
    assert seq.status == "feasible"  # a result that does not prove optimality says so
    mesh, prob = pipeline_case("annulus").args("generator_solver")
    from polarinterp.plugins.generator_solver import GreedyGeneratorSolver

    assert GreedyGeneratorSolver().solve(mesh, prob).status == "optimal"  # nothing to choose


def test_synchronizer_statuses() -> None:
    from polarinterp.backends.sdp_cvxpy import SCSSDP
    from polarinterp.plugins.synchronizer import (
        ChainSynchronizer,
        EigenSynchronizer,
        SDPSynchronizer,
    )

    (prob,) = pipeline_case("torus").args("synchronizer")
    assert ChainSynchronizer().synchronize(prob).status == "optimal"
    assert EigenSynchronizer().synchronize(prob).status == "feasible"  # no certificate
    sdp = SDPSynchronizer(backends={"sdp": SCSSDP({"eps": 1e-7})}).synchronize(prob)
    assert sdp.status == ("optimal" if sdp.relaxation_gap <= 1e-6 * max(1.0, abs(sdp.objective))
                          else "feasible")


def test_report_has_the_generator_status(tmp_path) -> None:
    from polarinterp.run import run_config
    from polarinterp.run.report import build_report

    cfg = tmp_path / "run.yaml"
    cfg.write_text(
        "mesh: torus:16\nN: 1\nframes: 4\nkeyframes:\n"
        "  - design: {method: smoothest}\n  - design: {method: smoothest}\n"
        "stages: {generator_solver: greedy}\n"
    )
    report = build_report(run_config(cfg))
    gen = report["statuses"][0]["generator_solver"]
    assert gen["status"] in ("optimal", "feasible")
    tight = gen["objective"] <= gen["relaxed_objective"] + 1e-9 * max(1.0, gen["relaxed_objective"])
    assert (gen["status"] == "optimal") == tight
