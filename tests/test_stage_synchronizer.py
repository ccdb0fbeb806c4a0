"""Synchronizer (§9, eq. 9, ``polarinterp/plugins/synchronizer.py``).

The exact chain solve is never worse than the eigenvector or SDP relaxations, and fixes
the end frames.
"""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp.plugins.synchronizer import chain_sync_angles

from tests.pipeline_helpers import case, synchronize


def test_chain_sync_beats_relaxations_and_fixes_the_ends() -> None:
    c = case("torus")
    m, f0, f1 = c.mesh, c.f0, c.f1
    rng = np.random.default_rng(3)
    n = 6
    t = np.linspace(0, 1, n + 1)
    angles = (1 - t)[:, None] * f0.angles + t[:, None] * f1.angles
    angles = angles + rng.uniform(-np.pi, np.pi, size=(n + 1, 1))  # scramble the rotations
    res = {
        meth: synchronize(m, 1, angles, f0.angles, f1.angles, meth)
        for meth in ("chain", "eigen", "sdp")
    }
    for r in res.values():
        for k, f in ((0, f0), (n, f1)):
            rot = np.angle(np.exp(1j * (r.angles[k] - f.angles)))
            assert np.abs(rot).max() < 1e-6 or np.ptp(rot) < 1e-9
    assert res["chain"].objective <= res["eigen"].objective + 1e-9
    assert res["chain"].objective <= res["sdp"].objective + 1e-6


@pytest.mark.parametrize("seed", range(8))
def test_chain_sync_angles_is_globally_optimal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 3
    c = rng.normal(size=n) + 1j * rng.normal(size=n)
    g0, gn = rng.uniform(-np.pi, np.pi, size=2)
    gamma = chain_sync_angles(c, g0, gn)
    assert gamma[0] == g0
    assert np.cos(gamma[-1] - gn) == pytest.approx(1.0)

    def value(g):  # type: ignore[no-untyped-def]
        return sum((np.exp(1j * (g[k - 1] - g[k])) * c[k - 1]).real for k in range(1, n + 1))

    grid = np.linspace(-np.pi, np.pi, 121)
    best = max(value([g0, a, b, gn]) for a in grid for b in grid)
    assert value(gamma) >= best - 1e-9
