"""MagnitudeInterpolator (``polarinterp/plugins/magnitude_interpolator.py``) and the
linear baseline (``polarinterp/run/baseline.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.errors import PluginError
from polarinterp.registry import get_plugin_manager
from polarinterp.run.baseline import linear_baseline
from tests.pipeline_helpers import case, magnitudes


def test_magnitudes_log_linear() -> None:
    m0 = np.array([1.0, 2.0, 0.0, 1.0])
    m1 = np.array([1.0, 8.0, 2.0, 4.0])
    t = np.array([0.0, 0.5, 1.0])
    out = magnitudes(m0, m1, t)
    np.testing.assert_array_equal(out[:, 0], 1.0)
    np.testing.assert_allclose(out[1], [1.0, 4.0, 1.0, 2.0])
    np.testing.assert_allclose(out[0], m0)
    np.testing.assert_allclose(out[2], m1)
    np.testing.assert_allclose(magnitudes(m0, m1, t, "linear")[1], (m0 + m1) / 2)
    # an unknown interpolation is an unknown stage name
    with pytest.raises(PluginError, match="cubic"):
        get_plugin_manager(autoload=False).stage("magnitude_interpolator", "cubic")


def test_linear_baseline_ends() -> None:
    c = case("torus")
    f0, f1 = c.f0, c.f1
    ang, mag = linear_baseline(f0, f1, np.array([0.0, 0.5, 1.0]))
    assert f0.angle_error(type(f0)(1, ang[0], mag[0])).max() < 1e-12
    assert f1.angle_error(type(f1)(1, ang[2], mag[2])).max() < 1e-12
