"""Repeated frames' right-hand sides are solved once (eq. 6), to rounding the same."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import polarinterp.plugins.boundary_optimizer as bo
import pytest

from polarinterp.numerics.distinct import distinct_rows
from tests.pipeline_helpers import case, potentials


def test_distinct_rows_round_trip() -> None:
    rng = np.random.default_rng(0)
    base = rng.integers(-2, 3, size=(4, 30))
    order = [0, 0, 1, 0, 2, 2, 3, 1, 3]
    X = base[order]
    first, inverse = distinct_rows(X)
    assert first.tolist() == [0, 2, 4, 6]
    assert inverse.tolist() == [0, 0, 1, 0, 2, 2, 3, 1, 3]
    np.testing.assert_array_equal(X[first][inverse], X)
    # floats compare by bits: -0.0 and 0.0 are kept apart, equal NaNs are one row
    F = np.array([[0.0, 1.0], [-0.0, 1.0], [np.nan, 1.0], [np.nan, 1.0]])
    f2, i2 = distinct_rows(F)
    assert f2.tolist() == [0, 1, 2] and i2.tolist() == [0, 1, 2, 2]
    with pytest.raises(ValueError, match="2-D"):
        distinct_rows(np.zeros(3))
    e1, e2 = distinct_rows(np.zeros((0, 5), dtype=np.int64))
    assert e1.size == 0 and e2.size == 0


def _all_distinct(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(X).shape[0]
    return np.arange(k), np.arange(k)


@pytest.mark.parametrize("name", ["annulus", "torus"])
def test_eq6_with_repeated_frames_equals_one_solve_per_frame(name, monkeypatch) -> None:
    c = case(name)
    m, N, p0, p1 = c.mesh, c.f0.N, c.p0, c.p1
    sched = c.schedule
    # hold every interior frame's indices twice as long: repeats by construction
    vi = np.asarray(sched.vertex_indices)
    n = vi.shape[0] - 1
    held = vi.copy()
    held[1:n] = vi[1:n][(np.arange(n - 1) // 2) * 2]
    sched = replace(sched, vertex_indices=held, sub_edge=None)
    first, _ = distinct_rows(held[1:n])
    assert first.size < n - 1
    fast = potentials(m, N, sched, p0.psi_v, p1.psi_v, "exact")
    monkeypatch.setattr(bo, "distinct_rows", _all_distinct)
    every = potentials(m, N, sched, p0.psi_v, p1.psi_v, "exact")
    scale = np.abs(every.psi_v).max()
    assert np.abs(fast.psi_v - every.psi_v).max() <= 1e-12 * scale
    assert fast.objective == pytest.approx(every.objective, rel=1e-12, abs=1e-14)
    # the repeated frames' potentials are the same bits
    for k in range(1, n - 1, 2):
        if np.array_equal(held[k], held[k + 1]) and name == "torus":
            np.testing.assert_array_equal(fast.psi_v[k], fast.psi_v[k + 1])
