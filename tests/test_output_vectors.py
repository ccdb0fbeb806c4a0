"""``field.npz``'s vectors: :func:`polarinterp.run.outputs.unit_vectors`."""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.run.outputs import unit_vectors


@pytest.mark.parametrize("N", [1, 4])
def test_unit_vectors_are_the_unit_fields_vectors_bit_for_bit(N: int) -> None:
    m = TriMesh.builtin("torus:24")
    rng = np.random.default_rng(N)
    a = rng.uniform(-10.0, 10.0, m.n_faces)
    a[:3] = [0.0, -0.0, np.pi]
    got = unit_vectors(m, N, a)
    ref = NRoSyField.unit(N, a).vectors(m)
    assert got.shape == (m.n_faces, 3)
    np.testing.assert_array_equal(got.view(np.uint64), ref.view(np.uint64))


def test_unit_vectors_refuse_non_finite_angles_as_the_field_does() -> None:
    m = TriMesh.builtin("torus:24")
    a = np.zeros(m.n_faces)
    a[5] = np.nan
    with pytest.raises(InputError, match="face 5"):
        unit_vectors(m, 1, a)
    with pytest.raises(InputError):
        unit_vectors(m, 1, np.zeros((2, m.n_faces)))
