"""Signed OT matching (§5): every method gives an integral optimum of the same value."""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.errors import InputError, TopologyError
from polarinterp.field import decompose
from polarinterp.field.design import design_from_indices
from polarinterp.field.matching import Indices
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.geodesics import EdgeDijkstra, SiteGeodesics
from polarinterp.pipeline.matching import (
    match_indices,
    min_cost_flow_transport,
    solve_signed_transport,
)

METHODS = ["lp", "milp", "cvxpy", "flow"]


def nearest(mesh: TriMesh, p) -> int:
    inner = np.flatnonzero(mesh.interior_vertices)
    return int(inner[np.argmin(np.linalg.norm(mesh.V[inner] - np.asarray(p), axis=1))])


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
        plan, status, _, gap = solve_signed_transport(C, q0, q1, method=method)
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
    mt = match_indices(m, i0, i1, method=method)
    assert mt.integral and mt.status == "optimal"
    np.testing.assert_array_equal(mt.plan.sum(axis=1), mt.q0)
    np.testing.assert_array_equal(mt.plan.sum(axis=0), mt.q1)
    kinds = {(a[0], b[0]) for a, b, _ in mt.transfers()}
    assert ("vertex", "loop") in kinds and ("loop", "vertex") in kinds
    ref = match_indices(m, i0, i1, method="flow")
    assert mt.objective == pytest.approx(ref.objective, rel=1e-7)
    d = mt.to_dict()
    assert all({"from", "to", "amount"} <= set(x) for x in d)


def test_nonzero_loops_option(annulus_pair) -> None:
    m, i0, i1 = annulus_pair
    mt = match_indices(m, i0, i1, loops="nonzero")
    assert ("loop", 1) not in mt.sources and ("loop", 0) in mt.sources
    assert ("loop", 0) not in mt.targets and ("loop", 1) in mt.targets


def test_costs_are_squared_geodesic_distances(annulus_pair) -> None:
    m, i0, i1 = annulus_pair
    sg = SiteGeodesics(m, EdgeDijkstra(m))
    mt = match_indices(m, i0, i1, geodesics=sg)
    for a, i in zip(mt.sources, range(len(mt.sources)), strict=True):
        for b, j in zip(mt.targets, range(len(mt.targets)), strict=True):
            assert mt.cost[i, j] == pytest.approx(sg.distance(a, b) ** 2)
    # a loop is at distance 0 from itself, and a loop path ends on the loop
    assert sg.distance(("loop", 0), ("loop", 0)) == 0.0
    v = mt.sources[0]
    path = sg.path(v, ("loop", 1))
    assert path[0] == v[1] and m.topology.vertex_loop[path[-1]] == 1


def test_mismatched_N_is_an_input_error(annulus_pair) -> None:
    m, i0, _ = annulus_pair
    i2 = Indices(2, i0.vertex * 2, i0.boundary * 2, i0.generator, i0.chi)
    with pytest.raises(InputError, match="different symmetry orders"):
        match_indices(m, i0, i2)


def test_index_theorem_violation_is_a_topology_error(annulus_pair) -> None:
    m, i0, i1 = annulus_pair
    bad = Indices(1, i1.vertex.copy(), i1.boundary + np.array([1, 0]), i1.generator, i1.chi)
    with pytest.raises(TopologyError, match="index theorem"):
        match_indices(m, i0, bad)


def test_indices_of_another_mesh_are_an_input_error(annulus_pair) -> None:
    _, i0, _ = annulus_pair
    other = TriMesh.builtin("icosphere:1")
    with pytest.raises(InputError, match="do not fit"):
        match_indices(other, i0, i0)
