"""Keyframe design: prescribed indices (exactly recovered) and smoothest fields."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file
from meshes import generated

from polarinterp.errors import InputError, TopologyError
from polarinterp.field import decompose, field_indices
from polarinterp.field.design import design_from_indices, design_smoothest
from polarinterp.mesh import TriMesh


def far_apart_interior(m: TriMesh, k: int, seed: int = 0) -> list[int]:
    """k interior vertices spread out (farthest-point sampling on Euclidean distance),
    away from the boundary and from sharp corners."""
    inner = np.flatnonzero(m.interior_vertices)
    # stay away from the boundary: drop vertices adjacent to it
    bnd = m.topology.boundary_vertex_mask
    t = m.topology
    near = np.zeros(m.n_vertices, bool)
    e = t.edges[bnd[t.edges].any(axis=1)]
    near[e.reshape(-1)] = True
    inner = inner[~near[inner]]
    # and from sharp corners (genus_surface keeps voxel corners with K̄ = π/2), where a
    # singularity's rotation exceeds π/N per edge
    inner = inner[np.abs(m.angle_defect[inner]) < 0.2]
    rng = np.random.default_rng(seed)
    picks = [int(rng.choice(inner))]
    d = np.linalg.norm(m.V[inner] - m.V[picks[0]], axis=1)
    for _ in range(k - 1):
        picks.append(int(inner[np.argmax(d)]))
        d = np.minimum(d, np.linalg.norm(m.V[inner] - m.V[picks[-1]], axis=1))
    return picks


@pytest.mark.parametrize(
    "spec, N, indices",
    [
        ("icosphere:3", 1, [1, 1]),
        ("icosphere:3", 4, [1] * 8),
        ("icosphere:3", 5, [1] * 10),
        ("icosphere:3", 2, [2, 1, 1, -1, 1]),
        ("torus", 4, [1, -1]),
        ("torus", 1, []),
        ("genus2", 4, [-1] * 8),
        ("genus3", 2, [-1] * 8),
    ],
)
def test_design_gives_exactly_the_prescribed_indices(spec, N, indices):
    m = generated(spec)
    verts = far_apart_interior(m, len(indices)) if indices else []
    sing = dict(zip(verts, indices, strict=True))
    res = design_from_indices(m, N, sing)
    _, got = field_indices(m, res.field)
    assert {s["vertex"]: s["index"] for s in got.singularities()} == sing
    assert np.array_equal(got.generator, res.indices.generator)
    assert got.theorem_holds
    # trivial connection: the detail part is zero
    assert np.abs(decompose(m, res.field).psi_f).max() < 1e-8


def test_design_prescribed_generator_indices_on_torus():
    m = generated("torus")
    sing = dict(zip(far_apart_interior(m, 2), [1, -1], strict=True))
    free = design_from_indices(m, 4, sing)
    wanted = (free.indices.generator + np.array([1, -2])).tolist()
    res = design_from_indices(m, 4, sing, generators=wanted)
    _, got = field_indices(m, res.field)
    assert got.generator.tolist() == wanted
    assert res.chosen_generators == ()
    assert free.chosen_generators == (0, 1)


def test_design_chooses_boundary_indices_with_the_theorem():
    m = generated("annulus")
    v = far_apart_interior(m, 2)
    res = design_from_indices(m, 4, {v[0]: 1, v[1]: 1})
    assert res.chosen_boundary == (0, 1)
    assert res.indices.boundary.sum() == 4 * m.chi - 2
    _, got = field_indices(m, res.field)
    assert got.boundary.tolist() == res.indices.boundary.tolist()
    # prescribing one loop leaves the other to the tool, still satisfying the theorem
    res2 = design_from_indices(m, 4, {v[0]: 1, v[1]: 1}, boundary={0: 2})
    assert res2.indices.boundary.tolist() == [2, -4]
    _, got2 = field_indices(m, res2.field)
    assert got2.boundary.tolist() == [2, -4]


def test_chosen_boundary_indices_are_smoothest():
    """The tool's loop choice has lower energy than any other admissible ±1 variation."""
    m = generated("annulus")
    v = far_apart_interior(m, 2)
    best = design_from_indices(m, 4, {v[0]: 1, v[1]: -1})
    e_best = best.psi_v @ (m.laplacian @ best.psi_v)
    b = best.indices.boundary
    for d in (-1, 1):
        other = design_from_indices(m, 4, {v[0]: 1, v[1]: -1}, boundary=[b[0] + d, b[1] - d])
        assert other.psi_v @ (m.laplacian @ other.psi_v) > e_best


def test_radial_design_on_disk():
    m = generated("disk")
    res = design_from_indices(m, 1, {0: 1})
    assert res.indices.boundary.tolist() == [0]
    _, got = field_indices(m, res.field)
    assert got.singularities() == [{"vertex": 0, "index": 1}]


def test_index_theorem_violation_names_the_required_sum():
    m = generated("icosphere:3")
    with pytest.raises(TopologyError, match=r"sum to 1, but must sum to N·χ = 4·2 = 8"):
        design_from_indices(m, 4, {0: 1})
    a = generated("annulus")
    v = far_apart_interior(a, 1)
    with pytest.raises(TopologyError, match="must sum to"):
        design_from_indices(a, 4, {v[0]: 1}, boundary=[0, 0])


def test_design_input_errors():
    m = generated("annulus")
    with pytest.raises(InputError, match="out of range"):
        design_from_indices(m, 4, {10**6: 1})
    bv = int(m.boundary_loops[0][0])
    with pytest.raises(InputError, match=f"vertex {bv} lies on boundary loop 0") as err:
        design_from_indices(m, 4, {bv: 1})
    assert "boundary_indices in a config" in str(err.value)  # both spellings named
    assert "--boundary LOOP:INDEX" in str(err.value)
    with pytest.raises(InputError, match="boundary loop 7 does not exist"):
        design_from_indices(m, 4, {}, boundary={7: 1})
    t = generated("torus")
    with pytest.raises(InputError, match="generator 2 does not exist"):
        design_from_indices(t, 4, {}, generators={2: 0})


def test_too_coarse_mesh_is_reported():
    m = generated("icosphere:3")
    v = far_apart_interior(m, 2)
    # an index-+2 vector-field singularity rotates the field by 4π around one vertex:
    # more than π/N per edge for N=4 on a valence-6 vertex
    with pytest.raises(TopologyError, match="too coarse"):
        design_from_indices(m, 4, {v[0]: 6, v[1]: 2})


@pytest.mark.parametrize("spec", ["icosphere:3", "torus", "annulus", "genus2"])
def test_smoothest_field_is_smooth_and_reproducible(spec):
    m = generated(spec)
    a = design_smoothest(m, 4, seed=3)
    b = design_smoothest(m, 4, seed=3)
    assert np.array_equal(a.angles, b.angles)
    _, idx = field_indices(m, a)
    assert idx.theorem_holds
    # smoother than a random field: mean |θ| small
    from polarinterp.field import principal_matching

    assert np.abs(principal_matching(m, a)).mean() < 0.1


def test_smoothest_with_alignment_has_detail_part_and_honours_constraints():
    m = TriMesh.from_file(shared_file("bumpy.off"))
    align = {0: 0.3, 500: 1.2, 1500: -0.7}
    f = design_smoothest(m, 4, align)
    for face, ang in align.items():
        d = np.angle(np.exp(4j * (f.angles[face] - ang)))
        assert abs(d) < 1e-9
    p = decompose(m, f)
    assert np.abs(p.psi_f).max() > 1e-3  # a realistic keyframe, not a trivial connection
    assert p.indices.theorem_holds
    with pytest.raises(InputError, match="face 999999"):
        design_smoothest(m, 4, {999999: 0.0})
