"""Sharp cones keep their least index in every frame (numerics.sites.held_indices).

A vertex whose angle defect no legal field can cancel at this N (a cone of a coarse mesh)
carries a nonzero index in every legal field; a frame that moved it away would leave the
cone at index 0, which no connection under π/N can carry there (principal matching then
sees other singularities).
"""

from __future__ import annotations

import numpy as np

from polarinterp.field import field_indices
from polarinterp.field.design import design_from_indices, design_smoothest
from polarinterp.field.realisable import forced_indices
from polarinterp.mesh import TriMesh
from polarinterp.mesh.generate import icosphere
from polarinterp.numerics.sites import held_indices, keyframe_sites
from polarinterp.run import interpolate


def cone_sphere() -> TriMesh:
    V, F = icosphere(2)
    V = V.copy()
    V[0] *= 2.0  # valence 5, angle defect ≈ 4.8 rad: index +1/4 at least (N = 4)
    return TriMesh(V, F, source="cone-icosphere:2")


def test_held_indices_are_the_cones_least_index_where_both_keyframes_carry_it() -> None:
    m = cone_sphere()
    assert forced_indices(m, 4) == {0: 1}
    k0 = design_from_indices(m, 4, {0: 1, 3: 1, 5: 1, 7: 1, 9: 1, 11: 1, 20: 1, 30: 1}).indices
    k1 = design_from_indices(m, 4, {0: 2, 4: 1, 6: 1, 8: 1, 10: 1, 21: 1, 31: 1}).indices
    held = held_indices(m, k0, k1)
    assert held[0] == 1 and np.count_nonzero(held) == 1
    src, tgt = keyframe_sites(m, k0, k1, held=held)
    # the cone is a site only with what travels: 0 at keyframe 0, +1 at keyframe 1
    assert ("vertex", 0) not in src.as_list()
    assert tgt.index[tgt.as_list().index(("vertex", 0))] == 1
    assert int(src.index.sum()) == int(tgt.index.sum())
    flat = TriMesh.builtin("icosphere:2")
    i0, i1 = (design_from_indices(flat, 4, {v: 1 for v in range(8)}).indices for _ in (0, 1))
    assert not held_indices(flat, i0, i1).any()  # no cone: nothing held


def test_a_run_keeps_the_cone_singular_and_every_frame_as_prescribed() -> None:
    m = cone_sphere()
    f0 = design_from_indices(m, 4, {0: 1, 3: 1, 5: 1, 7: 1, 9: 1, 11: 1, 20: 1, 30: 1}).field
    f1 = design_smoothest(m, 4, seed=1)
    assert field_indices(m, f1)[1].vertex[0] >= 1
    res = interpolate(m, f0, f1, 12)
    assert (res.vertex_indices[:, 0] >= 1).all()
    for k in range(res.n_frames):
        _, got = field_indices(m, res.field(k))
        assert np.array_equal(got.vertex, res.vertex_indices[k]), k
