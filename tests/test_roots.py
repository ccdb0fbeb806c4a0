"""``brent_root`` against ``scipy.optimize.brentq`` (same algorithm, same tolerance)."""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp.plugins.synchronizer import chain_sync_angles
from scipy.optimize import brentq

from polarinterp.errors import NumericalError
from polarinterp.numerics.roots import RTOL, brent_root


def _functions():
    rng = np.random.default_rng(0)
    yield lambda x: x**3 - 2 * x - 5, 2.0, 3.0
    yield np.cos, 0.0, 3.0
    yield lambda x: np.exp(x) - 1e-3, -20.0, 5.0
    yield lambda x: (x - 1e-9) ** 3, -1.0, 2.0  # triple root: bisection's share
    yield lambda x: np.arctan(1e6 * (x - 0.3)), -1.0, 1.0  # a step
    for _ in range(200):  # the synchroniser's kind: a sum of arcsines minus a level
        a = rng.uniform(0.1, 3.0, rng.integers(2, 30))
        lam = rng.uniform(-0.9, 0.9) * a.min()
        s = float(np.arcsin(lam / a).sum())
        yield (lambda x, a=a, s=s: float(np.arcsin(np.clip(x / a, -1, 1)).sum() - s),
               -a.min(), a.min())  # fmt: skip


@pytest.mark.parametrize("xtol", [1e-15, 2e-12, 1e-6])
def test_brent_root_matches_brentq(xtol: float) -> None:
    same = total = 0
    failed = 0
    for f, a, b in _functions():
        try:
            ref = brentq(f, a, b, xtol=xtol)
        except RuntimeError:  # brentq gives up: so does brent_root, after as many steps
            with pytest.raises(NumericalError):
                brent_root(f, a, b, xtol=xtol)
            failed += 1
            continue
        got = brent_root(f, a, b, xtol=xtol)
        assert abs(got - ref) <= 2 * (xtol + RTOL * abs(ref)), (a, b)
        assert np.sign(f(got - 2 * (xtol + RTOL * abs(got)))) != np.sign(
            f(got + 2 * (xtol + RTOL * abs(got)))
        ) or f(got) == 0.0
        same += got == ref
        total += 1
    assert same == total  # the same operations in the same order: the same doubles
    assert failed <= 2 and total >= 200


def test_brent_root_errors() -> None:
    with pytest.raises(ValueError, match="same sign"):
        brent_root(lambda x: x * x + 1, -1.0, 1.0)
    with pytest.raises(ValueError, match="xtol"):
        brent_root(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(ValueError, match="rtol"):
        brent_root(lambda x: x, -1.0, 1.0, rtol=1e-17)
    with pytest.raises(NumericalError, match="did not converge"):
        brent_root(lambda x: x**3, -1.0, 2.0, xtol=1e-300, maxiter=3)
    assert brent_root(lambda x: x, 0.0, 1.0) == 0.0


def test_chain_synchroniser_does_not_import_scipy_optimize() -> None:
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from polarinterp.plugins.synchronizer import chain_sync_angles\n"
        "rng = np.random.default_rng(1)\n"
        "c = rng.uniform(0.5, 2, 20) * np.exp(1j * rng.uniform(-1, 1, 20))\n"
        "chain_sync_angles(c, 0.3, -1.2)\n"
        "print('scipy.optimize' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_chain_sync_angles_is_optimal_against_a_grid() -> None:
    rng = np.random.default_rng(4)
    for _ in range(5):
        n = 6
        c = rng.uniform(0.5, 2, n) * np.exp(1j * rng.uniform(-2, 2, n))
        g = chain_sync_angles(c, 0.2, 1.1)
        assert np.isclose(np.angle(np.exp(1j * (g[-1] - 1.1))), 0.0, atol=1e-9)
        val = float(np.sum(np.real(np.exp(1j * (g[:-1] - g[1:])) * c)))
        for _ in range(300):  # no random feasible chain does better
            mid = rng.uniform(-np.pi, np.pi, n - 1)
            h = np.concatenate([[0.2], mid, [1.1]])
            assert val >= float(np.sum(np.real(np.exp(1j * (h[:-1] - h[1:])) * c))) - 1e-9
