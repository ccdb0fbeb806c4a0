"""Principal matching, indices, the index theorem and the polar round trip."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file
from meshes import GENERATED, generated, polar_disk
from test_mesh_core import SHARED_MESHES, any_mesh

from polarinterp.errors import InputError, TopologyError
from polarinterp.field import (
    NRoSyField,
    connection_indices,
    decompose,
    field_indices,
    principal_matching,
    reconstruct,
)
from polarinterp.field.design import design_smoothest
from polarinterp.field.polar import integrate_angles
from polarinterp.io.rawfield import read_rawfield
from polarinterp.mesh import TriMesh
from polarinterp.numerics.connection import detail_connection, smooth_connection

NS = (1, 2, 3, 4, 5, 6)


def random_field(m: TriMesh, N: int, seed: int = 0) -> NRoSyField:
    rng = np.random.default_rng(seed)
    return NRoSyField.unit(N, rng.uniform(-np.pi, np.pi, m.n_faces))


@pytest.mark.parametrize("N", NS)
@pytest.mark.parametrize("spec", GENERATED)
def test_index_theorem_random_and_smooth_fields(spec, N):
    m = generated(spec)
    for field in (random_field(m, N, seed=N), design_smoothest(m, N, seed=N)):
        _, idx = field_indices(m, field)
        assert idx.theorem_holds, (idx.index_sum, N * m.chi)
        assert idx.residual < 1e-8
        assert idx.generator.shape == (2 * m.genus,)
        assert idx.boundary.shape == (m.n_boundary_loops,)
        assert np.all(idx.vertex[~m.interior_vertices] == 0)


@pytest.mark.parametrize("name", SHARED_MESHES)
def test_index_theorem_and_round_trip_shared(name):
    """Index theorem for random and smooth fields, N = 1…6, and the round trip
    field → polar → field with max angle error < 1e-10, on every shared mesh."""
    m = any_mesh(name)
    for N in NS:
        fields = [random_field(m, N, seed=3 + N)]
        if m.n_faces <= 20000 and N in (1, 4):  # smooth fields: the smaller meshes
            fields.append(design_smoothest(m, N, seed=N))
        for f in fields:
            p = decompose(m, f)
            assert p.indices.theorem_holds, (N, p.indices.index_sum, N * m.chi)
            back = reconstruct(m, p)
            assert f.angle_error(back).max() < 1e-10
            assert p.residual < 1e-9


@pytest.mark.parametrize("N", NS)
@pytest.mark.parametrize("spec", GENERATED)
def test_round_trip_generated(spec, N):
    m = generated(spec)
    f = design_smoothest(m, N, seed=1)
    p = decompose(m, f)
    back = reconstruct(m, p)
    assert f.angle_error(back).max() < 1e-10
    # the components reassemble the principal-matching connection exactly
    theta = principal_matching(m, f)
    again = smooth_connection(m, p.psi_v, p.alpha) + detail_connection(m, p.psi_f)
    assert np.abs(again - theta)[m.interior_edges].max() < 1e-10
    # ψ_v solves Δ0 ψ_v = d0ᵀθ (= K − K̄) at every vertex, boundary included
    assert np.abs(m.laplacian @ p.psi_v - m.d0.T @ theta).max() < 1e-9
    # ψ_f is constant along every boundary loop
    for g in np.flatnonzero(np.bincount(m.face_group) > 1):
        vals = p.psi_f[m.face_group == g]
        assert np.ptp(vals) < 1e-12


def test_detail_is_a_phase():
    """Adding d1ᵀψ_f to θ multiplies face f's vector by e^{−iψ_f(f)} (docs/conventions.md)."""
    m = generated("icosphere:3")
    f = design_smoothest(m, 4, seed=0)
    p = decompose(m, f)
    root = m.dual_tree.root
    full = integrate_angles(
        m, smooth_connection(m, p.psi_v, p.alpha) + detail_connection(m, p.psi_f), p.theta0
    )
    smooth = integrate_angles(m, smooth_connection(m, p.psi_v, p.alpha), p.theta0 + p.psi_f[root])
    assert np.abs(np.angle(np.exp(1j * (full - (smooth - p.psi_f))))).max() < 1e-10


@pytest.mark.parametrize("N", NS)
def test_sign_radial_field_on_flat_disk(N):
    """A radial field on a flat disk has +N at the centre and 0 on the boundary."""
    V, F = polar_disk()
    m = TriMesh(V, F)
    c = m.V[m.F].mean(axis=1)
    f = NRoSyField.from_vectors(m, N, c)
    _, idx = field_indices(m, f)
    assert idx.singularities() == [{"vertex": 0, "index": N}]
    assert idx.boundary.tolist() == [0]
    assert idx.theorem_holds


@pytest.mark.parametrize("N", (1, 2, 4))
def test_sign_vortex_and_saddle(N):
    V, F = polar_disk()
    m = TriMesh(V, F)
    c = m.V[m.F].mean(axis=1)
    vortex = np.stack([-c[:, 1], c[:, 0], 0 * c[:, 0]], axis=1)
    _, idx = field_indices(m, NRoSyField.from_vectors(m, N, vortex))
    assert idx.singularities() == [{"vertex": 0, "index": N}]
    saddle = np.stack([c[:, 0], -c[:, 1], 0 * c[:, 0]], axis=1)
    _, idx = field_indices(m, NRoSyField.from_vectors(m, N, saddle))
    assert idx.singularities() == [{"vertex": 0, "index": -N}]
    assert idx.boundary.tolist() == [2 * N]


def test_bumpy_rawfield_has_eight_quarter_singularities():
    m = TriMesh.from_file(shared_file("bumpy.off"))
    raw = read_rawfield(shared_file("bumpy.rawfield"), normals=m.face_normals)
    f = NRoSyField.from_vectors(m, raw.N, raw.representative)
    _, idx = field_indices(m, f)
    assert raw.N == 4
    sings = idx.singularities()
    assert len(sings) == 8 and all(s["index"] == 1 for s in sings)


@pytest.mark.parametrize(
    "mesh_name, field_name",
    [("lilium.obj", "lilium.rawfield"), ("rockerarm.obj", "rockerarm.rawfield")],
)
def test_real_directional_fields(mesh_name, field_name):
    m = TriMesh.from_file(shared_file(mesh_name))
    raw = read_rawfield(shared_file(field_name), normals=m.face_normals)
    f = NRoSyField.from_vectors(m, raw.N, raw.representative)
    p = decompose(m, f)
    assert p.indices.theorem_holds
    assert f.angle_error(reconstruct(m, p)).max() < 1e-10
    # every one of the N vectors of the file is reproduced
    assert (
        np.abs(
            f.all_vectors(m) - raw.vectors / np.linalg.norm(raw.vectors, axis=2)[..., None]
        ).max()
        < 1e-4
    )


def test_non_trivial_connection_is_refused():
    m = generated("icosphere:3")
    theta = np.zeros(m.n_edges)
    theta[np.flatnonzero(m.interior_edges)[0]] = 0.3
    with pytest.raises(TopologyError, match="not an integer"):
        connection_indices(m, theta, 4)


def test_field_input_errors():
    m = generated("icosphere:3")
    with pytest.raises(InputError, match="N must be an integer"):
        NRoSyField.unit(0, np.zeros(m.n_faces))
    vec = m.face_normals.copy()  # normal to every face
    with pytest.raises(InputError, match="face 0"):
        NRoSyField.from_vectors(m, 1, vec)
    with pytest.raises(InputError, match="shape"):
        NRoSyField.from_vectors(m, 1, vec[:5])
    with pytest.raises(InputError, match="N=1 field with an N=2"):
        NRoSyField.unit(1, np.zeros(3)).angle_error(NRoSyField.unit(2, np.zeros(3)))
