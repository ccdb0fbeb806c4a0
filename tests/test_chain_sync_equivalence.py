"""The chain synchroniser's angles against the implementation they replaced (bit for bit).

``_chain_sync_angles_ref`` is the earlier :func:`chain_sync_angles`, kept verbatim: a
grid of ``arcsin`` per branch pattern, one winding at a time, ``np.clip`` in every
evaluation of the root finder. The current one forms the grid once (the flipped pattern
changes one column), scans every winding's sign changes at once and evaluates into a
scratch array; it must return the same doubles.
"""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp.plugins.synchronizer import chain_sync_angles

from polarinterp.numerics.roots import brent_root


def _chain_sync_angles_ref(c: np.ndarray, gamma0: float, gamma_n: float) -> np.ndarray:
    n = c.shape[0]
    a = np.abs(c)
    ph = np.angle(c)
    Phi = gamma0 - gamma_n + ph.sum()
    kstar = int(np.argmin(a))
    amin = float(a[kstar])
    best = None
    if amin <= 1e-14 * max(float(a.max(initial=0.0)), 1e-300):
        delta = np.zeros(n)
        delta[kstar] = Phi
        best = (0.0, delta)
    else:

        def deltas(lam, flip):  # type: ignore[no-untyped-def]
            d = np.arcsin(np.clip(lam / a, -1.0, 1.0))
            if flip:
                d[kstar] = np.pi - d[kstar]
            return d

        grid = np.linspace(-amin, amin, 2001)
        for flip in (False, True):
            D = np.arcsin(np.clip(grid[:, None] / a[None, :], -1.0, 1.0))
            if flip:
                D[:, kstar] = np.pi - D[:, kstar]
            vals = D.sum(axis=1)
            lo_m = int(np.floor((vals.min() - Phi) / (2 * np.pi))) - 1
            hi_m = int(np.ceil((vals.max() - Phi) / (2 * np.pi))) + 1
            for mwind in range(lo_m, hi_m + 1):
                S = Phi + 2 * np.pi * mwind
                r = vals - S
                for i in np.flatnonzero(np.sign(r[:-1]) * np.sign(r[1:]) <= 0):
                    if r[i] == 0.0:
                        lam = float(grid[i])
                    elif r[i + 1] == 0.0:
                        lam = float(grid[i + 1])
                    else:
                        lam = brent_root(
                            lambda x, f=flip, s=S: deltas(x, f).sum() - s,
                            grid[i],
                            grid[i + 1],
                            xtol=1e-15,
                        )
                    d = deltas(lam, flip)
                    val = float((a * np.cos(d)).sum())
                    if best is None or val > best[0] + 1e-13:
                        best = (val, d)
        if best is None:
            best = (0.0, np.full(n, Phi / n))
    delta = best[1]
    gamma = np.empty(n + 1)
    gamma[0] = gamma0
    for k in range(1, n + 1):
        gamma[k] = gamma[k - 1] + ph[k - 1] - delta[k - 1]
    return gamma


def _links(seed: int, n: int, kind: str) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    if kind == "smooth":  # a run's links: strong, slowly turning
        c = (0.9 + 0.1 * rng.random(n)) * np.exp(1j * rng.uniform(-0.05, 0.05, n))
    elif kind == "tiny":
        c *= 1e-6
    elif kind == "weak_link":  # one link near zero: the flipped branch matters
        c[rng.integers(n)] *= 1e-8
    elif kind == "equal":  # ties between candidates
        c[:] = 1.0
    return c


@pytest.mark.parametrize("kind", ["random", "smooth", "tiny", "weak_link", "equal"])
@pytest.mark.parametrize("n", [1, 2, 7, 50, 120])
def test_chain_sync_angles_same_bits_as_before(kind: str, n: int) -> None:
    for seed in range(6):
        c = _links(seed, n, kind)
        g0, gn = np.random.default_rng(100 + seed).uniform(-4.0, 4.0, size=2)
        ref = _chain_sync_angles_ref(c, float(g0), float(gn))
        got = chain_sync_angles(c, float(g0), float(gn))
        assert got.shape == ref.shape and got.dtype == ref.dtype
        np.testing.assert_array_equal(got.view(np.uint64), ref.view(np.uint64))


def test_chain_sync_angles_zero_link_unchanged() -> None:
    c = _links(3, 9, "random")
    c[4] = 0.0  # below the threshold: all of Φ on that link, no root finding
    ref = _chain_sync_angles_ref(c, 0.4, -1.1)
    np.testing.assert_array_equal(chain_sync_angles(c, 0.4, -1.1), ref)
