"""Topology, DEC operators, transport, tree–cotree and the harmonic basis."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import shared_file
from meshes import GENERATED, generated

from polarinterp.mesh import TriMesh
from polarinterp.mesh.generate import builtin_mesh

SHARED_MESHES = (
    "annulus.obj", "beetle.off", "bumpy.off", "chinese_lion.obj", "duck.obj", "flatmesh.off",
    "hole3.off", "igea.obj", "lilium.obj", "lion.off", "moomoo.off", "rockerarm.obj",
    "sphere.obj", "torus.obj",
)  # fmt: skip
#: (genus, boundary loops) per SOURCES.md
SHARED_TOPOLOGY = {
    "annulus.obj": (0, 2), "beetle.off": (0, 11), "bumpy.off": (0, 0),
    "chinese_lion.obj": (0, 0), "duck.obj": (0, 1), "flatmesh.off": (0, 5), "hole3.off": (3, 0),
    "igea.obj": (0, 0), "lilium.obj": (0, 1), "lion.off": (0, 1), "moomoo.off": (0, 0),
    "rockerarm.obj": (1, 0), "sphere.obj": (0, 0), "torus.obj": (1, 0),
}  # fmt: skip
EXPECTED_GENERATED = {
    "icosphere:3": (0, 0), "torus": (1, 0), "disk": (0, 1), "annulus": (0, 2),
    "genus2": (2, 0), "genus3": (3, 0),
}  # fmt: skip

_shared_cache: dict[str, TriMesh] = {}


def shared_mesh(name: str) -> TriMesh:
    if name not in _shared_cache:
        _shared_cache[name] = TriMesh.from_file(shared_file(name))
    return _shared_cache[name]


def any_mesh(spec: str) -> TriMesh:
    return generated(spec) if spec in GENERATED else shared_mesh(spec)


ALL = GENERATED + SHARED_MESHES


@pytest.mark.parametrize("spec", ALL)
def test_topology_matches_expected(spec):
    m = any_mesh(spec)
    g, b = EXPECTED_GENERATED.get(spec) or SHARED_TOPOLOGY[spec]
    assert (m.genus, m.n_boundary_loops) == (g, b)
    assert m.chi == 2 - 2 * g - b


@pytest.mark.parametrize("spec", ALL)
def test_discrete_gauss_bonnet(spec):
    m = any_mesh(spec)
    assert m.angle_defect.sum() == pytest.approx(2 * np.pi * m.chi, abs=1e-8)
    inner = m.interior_vertices
    total = m.angle_defect[inner].sum() + m.loop_defect.sum()
    assert total == pytest.approx(2 * np.pi * m.chi, abs=1e-8)


@pytest.mark.parametrize("spec", GENERATED)
def test_exterior_derivative_identities(spec):
    m = generated(spec)
    assert abs(m.d1 @ m.d0).max() == 0
    L = m.laplacian
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(L @ np.ones(m.n_vertices)).max() < 1e-10
    x = np.random.default_rng(0).standard_normal(m.n_vertices)
    assert x @ (L @ x) > 0
    assert np.all(m.star1[m.interior_edges] > 0) and np.all(m.star1[~m.interior_edges] == 0)


def test_edge_orientation_conventions():
    m = generated("icosphere:3")
    t = m.topology
    assert np.all(t.edges[:, 0] < t.edges[:, 1])
    for e in range(0, t.n_edges, 97):
        a, b = t.edges[e]
        L, R = t.edge_faces[e]
        fl, fr = list(m.F[L]), list(m.F[R])
        # the half-edge a -> b is in L, b -> a in R
        assert any(fl[k] == a and fl[(k + 1) % 3] == b for k in range(3))
        assert any(fr[k] == b and fr[(k + 1) % 3] == a for k in range(3))


def test_d0_transpose_is_ccw_circulation():
    """(d0ᵀθ)_v is the CCW circulation of a dual 1-form oriented L → R around v."""
    m = generated("disk")
    v = 0  # centre of the flat disk; normals point to +z, so CCW is seen from above
    t = m.topology
    edges = np.flatnonzero((t.edges == v).any(axis=1))
    centroid = m.V[m.F].mean(axis=1)
    theta = np.zeros(m.n_edges)
    theta[edges] = 1.0
    # crossing from L to R around v is CCW iff L comes before R in angle order around v
    for e in edges:
        L, R = t.edge_faces[e]
        aL = np.arctan2(*(centroid[L] - m.V[v])[[1, 0]])
        aR = np.arctan2(*(centroid[R] - m.V[v])[[1, 0]])
        ccw = np.angle(np.exp(1j * (aR - aL))) > 0
        sign = m.d0[e, v]
        assert (sign > 0) == ccw


@pytest.mark.parametrize("spec", ALL)
def test_transport_holonomy_is_angle_defect(spec):
    """Σ of ρ around an interior vertex (CCW) equals K̄_v modulo 2π."""
    m = any_mesh(spec)
    inner = np.flatnonzero(m.interior_vertices & ~m.ears)
    hol = (m.d0.T @ m.transport)[inner]  # (d0ᵀρ)_v: ρ summed CCW around v
    diff = np.angle(np.exp(1j * (hol - m.angle_defect[inner])))
    assert np.abs(diff).max() < 1e-8


@pytest.mark.parametrize("spec", ALL)
def test_generators_and_harmonic_basis(spec):
    m = any_mesh(spec)
    G, H, P = m.generators, m.harmonic, m.period_matrix
    assert G.shape == (2 * m.genus, m.n_edges) and H.shape == (m.n_edges, 2 * m.genus)
    # dual cycles are closed (net flow 0 at every face) and avoid boundary edges
    assert (G @ m.d1.T).count_nonzero() == 0
    assert G[:, ~m.interior_edges].count_nonzero() == 0
    if m.genus == 0:
        return
    # harmonic: closed (d0ᵀh = 0 at every vertex) and co-closed in the ⋆1⁻¹ metric
    assert np.abs(m.d0.T @ H).max() < 1e-9 * max(1.0, np.abs(H).max())
    inv = np.where(m.interior_edges, 1.0 / np.where(m.star1 > 0, m.star1, 1.0), 0.0)
    assert np.abs(m.d1_reduced @ (inv[:, None] * H)).max() < 1e-8 * np.abs(H).max() * inv.max()
    # period matrix symmetric positive definite: generators independent in homology
    assert np.abs(P - P.T).max() < 1e-8 * np.abs(P).max()
    assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0


def test_boundary_cycles_are_sums_of_vertex_cycles():
    m = generated("annulus")
    B = m.boundary_cycles
    assert B.shape == (2, m.n_edges)
    theta = np.random.default_rng(1).standard_normal(m.n_edges) * m.interior_edges
    circ = m.d0.T @ theta
    for b, lp in enumerate(m.boundary_loops):
        assert (B @ theta)[b] == pytest.approx(circ[lp].sum())


def test_boundary_loops_are_ordered_and_oriented():
    m = generated("annulus")
    t = m.topology
    for lp in m.boundary_loops:
        assert lp[0] == lp.min()
        for a, b in zip(lp, np.roll(lp, -1), strict=True):
            lo, hi = min(a, b), max(a, b)
            e = np.flatnonzero((t.edges[:, 0] == lo) & (t.edges[:, 1] == hi))
            assert e.size == 1 and not t.interior[e[0]]
            # the half-edge a -> b belongs to the edge's only face: surface on the left
            f = t.edge_faces[e[0], 0] if a < b else t.edge_faces[e[0], 1]
            assert f >= 0
    assert m.boundary_loops[0][0] < m.boundary_loops[1][0]


def test_operators_are_cached():
    V, F = builtin_mesh("icosphere:2")
    m = TriMesh(V, F)
    assert m.laplacian is m.laplacian and m.laplacian_factor is m.laplacian_factor
    assert m.harmonic is m.harmonic and m.dual_tree is m.dual_tree


def test_dual_tree_integration_recovers_potential():
    m = generated("torus")
    phi = np.random.default_rng(2).standard_normal(m.n_faces)
    t = m.topology
    omega = np.zeros(m.n_edges)
    it = t.interior
    omega[it] = phi[t.edge_faces[it, 1]] - phi[t.edge_faces[it, 0]]
    got = m.dual_tree.integrate(omega, phi[m.dual_tree.root])
    assert np.abs(got - phi).max() < 1e-12
    assert m.dual_tree.levels[0].tolist() == [m.dual_tree.root]


def test_ears_drop_out_of_poisson_systems():
    # a fan with an ear: face (0,1,2) has two boundary edges at vertex 1
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 0.5, 0], [0.5, -1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 5, 1]])
    m = TriMesh(V, F)
    assert m.ears.sum() >= 1
    rhs = m.laplacian @ np.arange(6.0)
    psi = m.solve_laplacian(rhs)
    assert np.abs(m.laplacian @ psi - rhs).max() < 1e-12
    assert np.all(psi[m.ears] == 0)


def test_mesh_summary_and_sparse_types():
    m = generated("genus2")
    s = m.summary()
    assert s["genus"] == 2 and s["chi"] == -2
    assert sp.issparse(m.d0) and sp.issparse(m.d1)
