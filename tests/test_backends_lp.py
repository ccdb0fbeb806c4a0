"""LP / MILP backends agree on signed optimal-transport matchings (§5, eq. 4/5).

Every test runs on every *available* LP backend (the ``lp_backend`` fixture).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import backend_params
from polarinterp.backends import backends_of_kind

from polarinterp.backend_kinds.lp import LinearProgram, LPResult, signed_transport_lp
from polarinterp.errors import InputError, PluginError, SolverError
from polarinterp.status import (
    SolveStatus,
    from_cvxpy,
    from_highs,
    from_iterative_info,
    require_optimal,
)

LP = backends_of_kind("lp")


@pytest.fixture(params=backend_params(LP))
def lp_backend(request) -> type[LinearProgram]:
    """Every available LP backend class."""
    return request.param


@pytest.fixture(params=backend_params([b for b in LP if "milp" in b.capabilities]))
def milp_backend(request) -> type[LinearProgram]:
    """Every available MILP-capable backend class."""
    return request.param


def transport_instance(seed: int, m: int = 6, n: int = 7):
    """Random points in the plane, integer supplies of both signs with equal totals."""
    rng = np.random.default_rng(seed)
    P0 = rng.uniform(0, 1, (m, 2))
    P1 = rng.uniform(0, 1, (n, 2))
    D2 = ((P0[:, None, :] - P1[None, :, :]) ** 2).sum(-1)
    q0 = rng.integers(-3, 4, m)
    q1 = rng.integers(-3, 4, n)
    q1[np.argmax(np.abs(q1))] += q0.sum() - q1.sum()
    assert q0.sum() == q1.sum() and (q0 < 0).any() and (q0 > 0).any()
    return D2, q0, q1


def reference_objective(D2, q0, q1) -> float:
    from scipy.optimize import linprog

    prob, _, _ = signed_transport_lp(D2, q0, q1)
    res = linprog(prob.c, A_eq=prob.A_eq, b_eq=prob.b_eq, bounds=(0, None), method="highs")
    assert res.status == 0
    return float(res.fun)


def check_plan(x, D2, q0, q1):
    m, n = D2.shape
    R = x[: m * n].reshape(m, n)
    S = x[m * n :].reshape(m, n)
    assert R.min() >= -1e-7 and S.min() >= -1e-7
    np.testing.assert_allclose((R - S).sum(1), q0, atol=1e-6)
    np.testing.assert_allclose((R - S).sum(0), q1, atol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_lp_backends_agree_on_signed_transport(lp_backend, seed):
    D2, q0, q1 = transport_instance(seed)
    prob, _, _ = signed_transport_lp(D2, q0, q1)
    res = require_optimal(lp_backend().solve_problem(prob), "signed OT")
    assert res.objective == pytest.approx(reference_objective(D2, q0, q1), rel=1e-6, abs=1e-8)
    check_plan(res.x, D2, q0, q1)
    assert res.solver.startswith(lp_backend.name) and res.time >= 0


@pytest.mark.parametrize("seed", range(4))
def test_milp_matches_lp_with_integral_plan(milp_backend, seed):
    D2, q0, q1 = transport_instance(seed)
    lp_obj = reference_objective(D2, q0, q1)
    prob, _, _ = signed_transport_lp(D2, q0, q1, integral=True)
    res = require_optimal(milp_backend().solve_problem(prob), "signed OT (MILP)")
    # the constraint matrix is totally unimodular: the LP optimum is already integral
    assert res.objective == pytest.approx(lp_obj, rel=1e-6, abs=1e-8)
    np.testing.assert_allclose(res.x, np.round(res.x), atol=1e-6)
    check_plan(res.x, D2, q0, q1)


def test_simplex_lp_plan_is_integral():
    for cls in LP:
        if cls.name == "highs-lp" and cls.available():
            D2, q0, q1 = transport_instance(11)
            prob, _, _ = signed_transport_lp(D2, q0, q1)
            x = require_optimal(cls().solve_problem(prob), "signed OT").x
            np.testing.assert_allclose(x, np.round(x), atol=1e-7)


def test_integrality_on_non_milp_backend_raises(lp_backend):
    if "milp" in lp_backend.capabilities:
        pytest.skip("MILP-capable")
    prob, _, _ = signed_transport_lp(*transport_instance(0), integral=True)
    with pytest.raises(PluginError, match="milp"):
        lp_backend().solve_problem(prob)


def test_infeasible_status(lp_backend):
    # x1 + x2 = -1 with x >= 0
    res = lp_backend().solve([1.0, 1.0], A_eq=[[1.0, 1.0]], b_eq=[-1.0])
    assert res.status is SolveStatus.INFEASIBLE, res.raw_status
    assert res.x is None
    with pytest.raises(SolverError, match="infeasible"):
        require_optimal(res, "toy")


def test_unbounded_status(lp_backend):
    # min -x1 s.t. x2 <= 1, x >= 0
    res = lp_backend().solve([-1.0, 0.0], A_ub=[[0.0, 1.0]], b_ub=[1.0])
    assert res.status is SolveStatus.UNBOUNDED, res.raw_status


def test_infeasible_transport_totals(lp_backend):
    D2, q0, q1 = transport_instance(3)
    q1 = q1.copy()
    q1[0] += 1  # totals differ
    prob, _, _ = signed_transport_lp(D2, q0, q1)
    assert lp_backend().solve_problem(prob).status is SolveStatus.INFEASIBLE


def test_bounds_and_inequalities(lp_backend):
    # min -x - 2y  s.t. x + y <= 4, -1 <= x <= 3, y <= 2.5
    res = lp_backend().solve(
        [-1.0, -2.0],
        A_ub=sp.csr_matrix([[1.0, 1.0]]),
        b_ub=[4.0],
        lb=[-1.0, -np.inf],
        ub=[3.0, 2.5],
    )
    require_optimal(res, "box LP")
    np.testing.assert_allclose(res.x, [1.5, 2.5], atol=1e-6)
    assert res.objective == pytest.approx(-6.5, abs=1e-6)


def test_bad_shapes_raise_input_error(lp_backend):
    with pytest.raises(InputError, match="A_eq"):
        lp_backend().solve([1.0, 1.0], A_eq=[[1.0, 1.0, 1.0]], b_eq=[1.0])
    with pytest.raises(InputError):
        lp_backend().solve([1.0, np.nan])
    with pytest.raises(InputError):
        lp_backend().solve([1.0], A_ub=[[1.0]])


def test_cvxpy_solver_option():
    cls = next(b for b in LP if b.name == "cvxpy")
    if not cls.available():
        pytest.skip(cls.unavailable_message())
    import cvxpy

    from polarinterp.errors import BackendUnavailableError

    D2, q0, q1 = transport_instance(2)
    prob, _, _ = signed_transport_lp(D2, q0, q1)
    ref = reference_objective(D2, q0, q1)
    for solver in {"HIGHS", "CLARABEL", "SCIPY"} & set(cvxpy.installed_solvers()):
        res = require_optimal(cls({"solver": solver}).solve_problem(prob), solver)
        assert res.objective == pytest.approx(ref, rel=1e-6)
        assert res.solver == f"cvxpy:{solver}"
    if "CLARABEL" in cvxpy.installed_solvers():
        iprob, _, _ = signed_transport_lp(D2, q0, q1, integral=True)
        with pytest.raises(PluginError, match="mixed-integer"):
            cls({"solver": "CLARABEL"}).solve_problem(iprob)
    with pytest.raises(BackendUnavailableError, match="NOSUCHSOLVER"):
        cls({"solver": "NOSUCHSOLVER"}).solve_problem(prob)


# -- status vocabulary ----------------------------------------------------------------------
def test_status_mappings():
    assert from_cvxpy("optimal") is SolveStatus.OPTIMAL
    assert from_cvxpy("optimal_inaccurate") is SolveStatus.OPTIMAL_INACCURATE
    assert from_cvxpy("infeasible_inaccurate") is SolveStatus.INFEASIBLE
    assert from_cvxpy("unbounded") is SolveStatus.UNBOUNDED
    assert from_cvxpy("user_limit") is SolveStatus.ITERATION_LIMIT
    assert from_cvxpy("infeasible_or_unbounded") is SolveStatus.ERROR
    assert from_cvxpy(None) is SolveStatus.ERROR
    assert from_highs("kOptimal") is SolveStatus.OPTIMAL
    assert from_highs("kTimeLimit") is SolveStatus.TIME_LIMIT
    assert from_highs("kIterationLimit") is SolveStatus.ITERATION_LIMIT
    assert from_highs("kSolveError") is SolveStatus.ERROR
    assert from_iterative_info(0) is SolveStatus.OPTIMAL
    assert from_iterative_info(17) is SolveStatus.ITERATION_LIMIT
    assert from_iterative_info(-1) is SolveStatus.ERROR
    assert str(SolveStatus.OPTIMAL) == "optimal"


def test_highs_status_enum_mapping():
    highspy = pytest.importorskip("highspy")
    S = highspy.HighsModelStatus
    assert from_highs(S.kOptimal) is SolveStatus.OPTIMAL
    assert from_highs(S.kInfeasible) is SolveStatus.INFEASIBLE
    assert from_highs(S.kUnbounded) is SolveStatus.UNBOUNDED
    assert from_highs(S.kTimeLimit) is SolveStatus.TIME_LIMIT


def test_require_optimal_message_names_everything():
    res = LPResult(SolveStatus.TIME_LIMIT, None, float("nan"), "kTimeLimit", "highs-milp", 1.0)
    with pytest.raises(SolverError) as info:
        require_optimal(res, "matching frame 3")
    msg = str(info.value)
    assert "highs-milp" in msg and "kTimeLimit" in msg and "matching frame 3" in msg
    inacc = LPResult(SolveStatus.OPTIMAL_INACCURATE, None, 0.0, "optimal_inaccurate", "x", 0.0)
    with pytest.raises(SolverError):
        require_optimal(inacc, "t")
    assert require_optimal(inacc, "t", allow_inaccurate=True) is inacc
