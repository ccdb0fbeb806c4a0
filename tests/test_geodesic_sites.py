"""Site distance matrices and the geodesic edge graph built from the mesh's edges."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from polarinterp.backends.geodesic_dijkstra import DijkstraGeodesic
from polarinterp.backends.geodesic_heat import HeatGeodesic

from polarinterp.backend_kinds.geodesic import edge_graph
from polarinterp.mesh import TriMesh
from polarinterp.numerics.geodesics import SiteGeodesics, prepared_geodesic, site_geodesics


def _same_csr(a: sp.csr_matrix, b: sp.csr_matrix) -> bool:
    return (
        a.shape == b.shape
        and np.array_equal(a.indptr, b.indptr)
        and np.array_equal(a.indices, b.indices)
        and np.array_equal(a.data, b.data)
    )


@pytest.mark.parametrize("spec", ["icosphere:2", "annulus:8", "torus:12"])
def test_edge_graph_from_mesh_edges_is_the_same_matrix(spec: str) -> None:
    mesh = TriMesh.builtin(spec)
    G0 = edge_graph(mesh.V, mesh.F)
    G1 = edge_graph(mesh.V, mesh.F, mesh.topology.edges)
    assert _same_csr(G0, G1)
    assert G1.nnz == 2 * mesh.n_edges and G1.has_sorted_indices


def test_prepared_geodesic_takes_the_mesh_edges() -> None:
    mesh = TriMesh.builtin("annulus:8")
    prep = prepared_geodesic(mesh, DijkstraGeodesic())
    assert prep._graph is None  # built on first use, from the mesh's edges
    assert _same_csr(prep.graph, edge_graph(mesh.V, mesh.F))
    direct = DijkstraGeodesic().prepare(mesh.V, mesh.F)  # no mesh: from F, as before
    assert _same_csr(direct.graph, prep.graph)
    assert np.array_equal(direct.path(3, 200), prep.path(3, 200))


def _pairwise(sg: SiteGeodesics, sources, targets) -> np.ndarray:
    return np.array([[sg.distance(a, b) for b in targets] for a in sources]).reshape(
        len(sources), len(targets)
    )


@pytest.mark.parametrize("backend", [None, HeatGeodesic()])
def test_distance_matrix_equals_pair_by_pair(backend) -> None:
    mesh = TriMesh.builtin("annulus:8")
    interior = np.flatnonzero(mesh.interior_vertices)
    v = [("vertex", int(i)) for i in interior[[5, 40, 77, 150]]]
    loops = [("loop", 0), ("loop", 1)]
    sources = [v[0], loops[0], v[1], v[2], loops[1]]
    targets = [v[1], loops[0], v[3], loops[1], v[0]]
    D = site_geodesics(mesh, backend).distance_matrix(sources, targets)
    other = TriMesh.builtin("annulus:8")  # its own cache: fields computed pair by pair
    fresh = SiteGeodesics(other) if backend is None else site_geodesics(other, backend)
    ref = _pairwise(fresh, sources, targets)
    assert D.shape == (5, 5)
    assert np.array_equal(D, ref)  # the same floats, not just close
    assert D[1, 1] == 0.0 and D[2, 0] == 0.0 and D[0, 4] == 0.0  # sites to themselves
    assert np.all(D[D != 0] > 0)


def test_distance_matrix_computes_no_field_for_a_site_alone_with_itself() -> None:
    mesh = TriMesh.builtin("annulus:8")
    sg = SiteGeodesics(mesh)
    D = sg.distance_matrix([("loop", 0)], [("loop", 0)])
    assert D.shape == (1, 1) and D[0, 0] == 0.0 and not sg.prepared
    assert sg.distance_matrix([], [("loop", 1)]).shape == (0, 1)
    assert sg.distance_matrix([("loop", 1)], []).shape == (1, 0)
