"""Reconstructor (§9, ``polarinterp/plugins/reconstructor.py``): tree and lsq agree to 1e-8."""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.field import decompose
from tests.pipeline_helpers import reconstruct, smoothest_pair


@pytest.mark.parametrize("spec", ["annulus:8", "torus:24"])
def test_tree_and_lsq_reconstruction_agree(spec: str) -> None:
    m, f0, f1 = smoothest_pair(spec, 4)
    p0, p1 = decompose(m, f0), decompose(m, f1)
    psi = np.stack([p0.psi_v, p1.psi_v])
    alpha = np.stack([p0.alpha, p1.alpha])
    psi_f = np.stack([p0.psi_f, p1.psi_f])
    tr = reconstruct(m, 4, psi, alpha, psi_f, "tree")
    ls = reconstruct(m, 4, psi, alpha, psi_f, "lsq")
    assert ls.residual.max() < 1e-8
    d = np.abs(np.angle(np.exp(4j * (tr.angles - ls.angles)))) / 4
    assert d.max() < 1e-8
    # up to the global rotation, frame k is the keyframe
    for k, f in enumerate((f0, f1)):
        rot = np.angle(np.exp(4j * (f.angles - tr.angles[k])))
        assert np.ptp(np.unwrap(rot)) < 1e-8
