"""Splatter (§6.1–6.2, ``polarinterp/plugins/splatter.py``): ends, index sums, timing."""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp.plugins.splatter import _spread_frame, splat

from polarinterp.errors import InputError
from polarinterp.stages import Sites
from tests.pipeline_helpers import case, index_sums, match, splat_matching, transfers


@pytest.mark.parametrize("name", ["annulus", "disk4", "torus"])
def test_splat_ends_are_the_keyframes_and_sums_hold(name: str) -> None:
    c = case(name)
    m, p0, p1, sp = c.mesh, c.p0, c.p1, c.schedule
    np.testing.assert_array_equal(sp.vertex_indices[0], p0.indices.vertex)
    np.testing.assert_array_equal(sp.vertex_indices[-1], p1.indices.vertex)
    np.testing.assert_array_equal(sp.boundary_budget[0], p0.indices.boundary)
    np.testing.assert_array_equal(sp.boundary_budget[-1], p1.indices.boundary)
    np.testing.assert_array_equal(index_sums(sp), p0.indices.N * m.chi)
    assert not np.any(sp.vertex_indices[:, ~m.interior_vertices])


def test_splat_moves_at_constant_speed_along_the_path() -> None:
    c = case("torus")
    m, sp = c.mesh, c.schedule
    moves = transfers(c.problem, c.matching)
    assert len(moves) == len(sp.paths)
    for (a, b, amount), path in zip(moves, sp.paths, strict=True):
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(m.V[path], axis=0), axis=1))])
        src = Sites.from_list([a], np.array([amount]))
        tgt = Sites.from_list([b], np.array([amount]))
        one = splat(m, src, tgt, np.array([[amount]]), c.n)
        for k, t in enumerate(one.times):
            (v,) = np.flatnonzero(one.vertex_indices[k])
            assert one.vertex_indices[k, v] == amount
            pos = s[list(path).index(v)]
            assert abs(pos - t * s[-1]) <= np.diff(s).max() / 2 + 1e-12


def test_splat_loop_timing() -> None:
    c = case("annulus")
    sp = c.schedule
    # vertex -> loop arrives by τ2 = 3/4; loop -> vertex leaves at τ1 = 1/4
    for k, t in enumerate(sp.times):
        n_sing = int(np.count_nonzero(sp.vertex_indices[k]))
        if 0 < t < 0.25 or 0.75 < t < 1:
            assert n_sing == 1
    prob, mt = match(c.mesh, c.p0.indices, c.p1.indices)
    none = splat_matching(c.mesh, prob, mt, c.n, loop_times=None)
    assert np.count_nonzero(none.vertex_indices[1]) == 2


def test_splat_rejects_bad_n_and_times() -> None:
    c = case("annulus")
    prob, mt = match(c.mesh, c.p0.indices, c.p1.indices)
    with pytest.raises(InputError):
        splat_matching(c.mesh, prob, mt, 0)
    with pytest.raises(InputError):
        splat_matching(c.mesh, prob, mt, 4, loop_times=(0.8, 0.2))


def test_spread_splits_crowded_vertices() -> None:
    c = case("annulus")
    m = c.mesh
    I = np.zeros(m.n_vertices, dtype=np.int64)
    v = int(np.flatnonzero(m.interior_vertices)[len(m.interior_vertices) // 3])
    I[v] = -3
    _spread_frame(m, I)
    assert I.sum() == -3 and np.abs(I).max() == 1 and I[v] == -1
    prob, mt = match(m, c.p0.indices, c.p1.indices)
    a, b = splat_matching(m, prob, mt, 6), splat_matching(m, prob, mt, 6, spread=True)
    np.testing.assert_array_equal(a.vertex_indices[[0, -1]], b.vertex_indices[[0, -1]])
    np.testing.assert_array_equal(index_sums(a), index_sums(b))


def test_spread_with_shared_orders_is_the_spread_without(monkeypatch) -> None:
    """Reusing the breadth-first orders across frames spreads every frame as searching
    afresh does, searches each crowded vertex once, and keeps no more than the budget."""
    import scipy.sparse.csgraph as csgraph
    from polarinterp.plugins import splatter as spl

    m = case("annulus").mesh
    inner = np.flatnonzero(m.interior_vertices)
    rng = np.random.default_rng(3)
    frames = []
    for _ in range(6):  # two stacks that stay put, one that moves
        I = np.zeros(m.n_vertices, dtype=np.int64)
        I[inner[40]], I[inner[200]] = 3, -2
        I[inner[rng.integers(300, inner.size)]] = 2
        frames.append(I)
    searched: list[int] = []
    bfs = csgraph.breadth_first_order

    def counting(A, v, **kw):  # type: ignore[no-untyped-def]
        searched.append(int(v))
        return bfs(A, v, **kw)

    monkeypatch.setattr(csgraph, "breadth_first_order", counting)  # imported per call
    orders: dict = {}
    prev_a: list = []
    prev_b: list = []
    for I in frames:
        a, b = I.copy(), I.copy()
        prev_a = _spread_frame(m, a, prev_a)
        prev_b = _spread_frame(m, b, prev_b, orders=orders)
        np.testing.assert_array_equal(a, b)
        assert prev_a == prev_b
        assert np.abs(b).max() == 1
    assert int(inner[40]) in orders and int(inner[200]) in orders
    assert searched.count(int(inner[40])) == 6 + 1  # six frames afresh, one shared search
    monkeypatch.setattr(spl, "SPREAD_ORDER_BYTES", 0)  # no budget: nothing kept
    none: dict = {}
    _spread_frame(m, frames[0].copy(), [], orders=none)
    assert none == {}
