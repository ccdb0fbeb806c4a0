"""DetailInterpolator (§8, eq. 8, ``polarinterp/plugins/detail_interpolator.py``).

The closed form and CG (with and without its block preconditioner) agree to 1e-8; both
are run without legalisation here (``tests/test_numerics_legalize.py`` covers it).
"""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.field import decompose
from tests.pipeline_helpers import detail, smoothest_pair


@pytest.mark.parametrize("spec", ["annulus:8", "torus:24", "icosphere:2"])
def test_detail_closed_form_and_cg_agree(spec: str) -> None:
    m, f0, f1 = smoothest_pair(spec, 2)
    p0, p1 = decompose(m, f0), decompose(m, f1)
    n = 5
    t = np.arange(n + 1) / n
    psi = (1 - t)[:, None] * p0.psi_v[None] + t[:, None] * p1.psi_v[None]
    alpha = (1 - t)[:, None] * p0.alpha[None] + t[:, None] * p1.alpha[None]
    cf = detail(m, psi, alpha, p0.psi_f, p1.psi_f, "closed")
    cg = detail(m, psi, alpha, p0.psi_f, p1.psi_f, "cg")
    plain = detail(m, psi, alpha, p0.psi_f, p1.psi_f, "cg", preconditioner=False)
    block = detail(m, psi, alpha, p0.psi_f, p1.psi_f, "cg", preconditioner="block")
    assert plain.iterations > block.iterations > cg.iterations
    assert cg.iterations <= 2  # the Kronecker preconditioner is the operator's inverse
    assert np.abs(cf.psi_f - block.psi_f).max() < 1e-8
    assert np.abs(cf.psi_f - cg.psi_f).max() < 1e-8
    assert np.abs(cf.psi_f - plain.psi_f).max() < 1e-8
    assert cf.objective == pytest.approx(cg.objective, rel=1e-10)
    np.testing.assert_allclose(cf.psi_f[0], p0.psi_f)
    np.testing.assert_allclose(cf.psi_f[-1], p1.psi_f)
    # constant along each boundary loop
    for k in range(n + 1):
        grp = m.face_group
        for gid in np.unique(grp[grp >= m.n_face_groups - m.n_boundary_loops]):
            vals = cf.psi_f[k][grp == gid]
            assert np.ptp(vals) < 1e-12
