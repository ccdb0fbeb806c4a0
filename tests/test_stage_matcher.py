"""Matcher (§5, ``polarinterp/plugins/matcher.py``): every implementation gives an
integral optimum of the same value."""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp.backends.lp_cvxpy import CvxpyLP
from polarinterp.backends.lp_highs import HighsMILP, HighsSimplex
from polarinterp.plugins.matcher import min_cost_flow_transport, solve_signed_transport

from polarinterp.errors import InputError, TopologyError
from polarinterp.field import decompose
from polarinterp.field.design import design_from_indices
from polarinterp.field.matching import Indices
from polarinterp.mesh import TriMesh
from polarinterp.numerics.geodesics import SiteGeodesics, default_geodesics
from polarinterp.stages.matcher import INTEGRAL_TOL
from tests.pipeline_helpers import match, nearest, transfers

METHODS = ["lp", "milp", "cvxpy", "flow"]


def _solve(C, q0, q1, method: str):  # type: ignore[no-untyped-def]
    """``(plan, status, solver, gap)`` of eq. 4 by ``method``'s solver."""
    if method == "flow":
        return min_cost_flow_transport(C, q0, q1), "optimal", "ssp-flow", 0.0
    lp = {"lp": HighsSimplex, "milp": HighsMILP, "cvxpy": CvxpyLP}[method]()
    return solve_signed_transport(C, q0, q1, lp, integral=method == "milp")


@pytest.fixture(scope="module")
def annulus_pair():
    m = TriMesh.builtin("annulus:12")
    d0 = design_from_indices(m, 1, {nearest(m, (0.7, 0, 0)): 1}, boundary={0: -1, 1: 0})
    d1 = design_from_indices(m, 1, {nearest(m, (-0.7, 0, 0)): 1}, boundary={0: 0, 1: -1})
    return m, decompose(m, d0.field).indices, decompose(m, d1.field).indices


@pytest.mark.parametrize("seed", range(6))
def test_methods_agree_on_random_signed_problems(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m, n = rng.integers(1, 6), rng.integers(1, 6)
    q0 = rng.integers(-3, 4, size=m)
    q1 = rng.integers(-3, 4, size=n)
    q1[-1] += q0.sum() - q1.sum()
    C = rng.random((m, n)) ** 2
    objs = []
    for method in METHODS:
        plan, status, _, gap = _solve(C, q0, q1, method)
        assert status == "optimal"
        assert plan.dtype == np.int64
        np.testing.assert_array_equal(plan.sum(axis=1), q0)
        np.testing.assert_array_equal(plan.sum(axis=0), q1)
        assert gap < 1e-6
        objs.append(float((C * np.abs(plan)).sum()))
    np.testing.assert_allclose(objs, objs[0], rtol=1e-7, atol=1e-9)


def test_flow_handles_zero_rows_and_ties() -> None:
    C = np.zeros((2, 2))
    plan = min_cost_flow_transport(C, np.array([0, 2]), np.array([1, 1]))
    np.testing.assert_array_equal(plan.sum(axis=0), [1, 1])
    np.testing.assert_array_equal(plan.sum(axis=1), [0, 2])


def test_flow_rejects_unbalanced() -> None:
    with pytest.raises(TopologyError):
        min_cost_flow_transport(np.ones((1, 1)), np.array([1]), np.array([2]))


@pytest.mark.parametrize("method", METHODS)
def test_annulus_matching_goes_through_the_loops(annulus_pair, method: str) -> None:
    m, i0, i1 = annulus_pair
    prob, mt = match(m, i0, i1, method)
    assert mt.max_fractionality <= INTEGRAL_TOL and mt.status == "optimal"
    np.testing.assert_array_equal(mt.plan.sum(axis=1), prob.sources.index)
    np.testing.assert_array_equal(mt.plan.sum(axis=0), prob.targets.index)
    kinds = {(a[0], b[0]) for a, b, _ in transfers(prob, mt)}
    assert ("vertex", "loop") in kinds and ("loop", "vertex") in kinds
    _, ref = match(m, i0, i1, "flow")
    assert mt.objective == pytest.approx(ref.objective, rel=1e-7)
    # the singularities.json contract: {"from": {kind: i}, "to": {kind: j}, "amount": T}
    d = [
        {
            "from": prob.sources.to_json(int(i)),
            "to": prob.targets.to_json(int(j)),
            "amount": int(mt.plan[i, j]),
        }
        for i, j in zip(*np.nonzero(mt.plan), strict=True)
    ]
    assert all({"from", "to", "amount"} <= set(x) for x in d)


def test_nonzero_loops_option(annulus_pair) -> None:
    m, i0, i1 = annulus_pair
    prob, _ = match(m, i0, i1, loops="nonzero")
    sources, targets = prob.sources.as_list(), prob.targets.as_list()
    assert ("loop", 1) not in sources and ("loop", 0) in sources
    assert ("loop", 0) not in targets and ("loop", 1) in targets


def test_costs_are_squared_geodesic_distances(annulus_pair) -> None:
    m, i0, i1 = annulus_pair
    sg = SiteGeodesics(m, default_geodesics(m))
    prob, _ = match(m, i0, i1, geodesics=sg)
    sources, targets = prob.sources.as_list(), prob.targets.as_list()
    for i, a in enumerate(sources):
        for j, b in enumerate(targets):
            assert prob.cost[i, j] == pytest.approx(sg.distance(a, b) ** 2)
    # a loop is at distance 0 from itself, and a loop path ends on the loop
    assert sg.distance(("loop", 0), ("loop", 0)) == 0.0
    v = sources[0]
    path = sg.path(v, ("loop", 1))
    assert path[0] == v[1] and m.topology.vertex_loop[path[-1]] == 1


def test_mismatched_N_is_an_input_error(annulus_pair) -> None:
    m, i0, _ = annulus_pair
    i2 = Indices(2, i0.vertex * 2, i0.boundary * 2, i0.generator, i0.chi)
    with pytest.raises(InputError, match="different symmetry orders"):
        match(m, i0, i2)


def test_index_theorem_violation_is_a_topology_error(annulus_pair) -> None:
    m, i0, i1 = annulus_pair
    bad = Indices(1, i1.vertex.copy(), i1.boundary + np.array([1, 0]), i1.generator, i1.chi)
    with pytest.raises(TopologyError, match="index theorem"):
        match(m, i0, bad)


def test_indices_of_another_mesh_are_an_input_error(annulus_pair) -> None:
    _, i0, _ = annulus_pair
    other = TriMesh.builtin("icosphere:1")
    with pytest.raises(InputError, match="do not fit"):
        match(other, i0, i0)
