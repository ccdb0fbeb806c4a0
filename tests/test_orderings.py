"""One fill-reducing ordering per mesh graph (polarinterp.mesh.orderings), shared by the
factorisations on that graph, never reused for a matrix outside it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from polarinterp.mesh import TriMesh
from polarinterp.mesh.orderings import OrderingStore, edge_graph, matrix_graph

pymetis = pytest.importorskip("pymetis")

from polarinterp.backends.poisson_scipy import ScipyMetis, nested_dissection  # noqa: E402


@pytest.fixture
def calls(monkeypatch):
    """Count ``pymetis.nested_dissection`` calls (the orderings computed)."""
    counter = {"n": 0}
    original = pymetis.nested_dissection

    def counted(*args, **kwargs):
        counter["n"] += 1
        return original(*args, **kwargs)

    monkeypatch.setattr(pymetis, "nested_dissection", counted)
    return counter


def _rhs(n: int, seed: int = 0) -> np.ndarray:
    b = np.random.default_rng(seed).standard_normal(n)
    return b - b.mean()


def test_one_ordering_for_delta0_and_the_heat_matrix(calls):
    # Δ0 (clamped cotan weights) and M + tΔ (unclamped: exact zeros where two opposite
    # angles sum to π/2) differ in their numerical patterns; both are on the vertex graph
    m = TriMesh.builtin("torus:24")
    m._poisson = "scipy-metis"
    D = m.laplacian
    heat = (sp.diags(np.full(m.n_vertices, 0.1)) + D).tocsr()
    i, j = m.topology.edges[0]
    heat[i, j] = heat[j, i] = 0.0  # an edge with zero weight, as the unclamped Laplacian has
    heat.eliminate_zeros()
    x0 = m.laplacian_factor.solve(_rhs(m.n_vertices))
    assert calls["n"] == 1
    y = m.poisson.prepare(heat).solve(_rhs(m.n_vertices, 1))
    assert calls["n"] == 1  # the vertex graph's ordering, reused
    # the same results as without a store (the backend orders each matrix itself)
    own = ScipyMetis()
    own.orderings = OrderingStore()
    assert np.allclose(y, own.prepare(heat).solve(_rhs(m.n_vertices, 1)), rtol=0, atol=1e-10)
    x1 = TriMesh.builtin("torus:24").laplacian_factor.solve(_rhs(m.n_vertices))
    assert np.allclose(x0, x1, rtol=0, atol=1e-10)
    rep = {r["name"]: r for r in m.factors.report()["orderings"]}
    assert rep["vertices"]["hits"] == 1 and rep["vertices"]["builds"] == 1
    assert rep["vertices"]["nodes"] == m.n_vertices and rep["vertices"]["bytes"] > 0


def test_face_graph_ordering_is_shared_and_kept_after_release(calls):
    from polarinterp.field.smoothest import DESIGN_FACTORS, shifted_system

    m = TriMesh.builtin("torus:24")
    m._poisson = "scipy-metis"
    shifted_system(m, 1)
    assert calls["n"] == 1
    m.face_laplacian_factor  # noqa: B018 - build it
    assert calls["n"] == 1
    m.factors.release(DESIGN_FACTORS)
    shifted_system(m, 1)  # rebuilt: the factor again, not the ordering
    assert calls["n"] == 1
    rep = {r["name"]: r for r in m.factors.report()["orderings"]}
    assert rep["faces"]["hits"] == 2


def test_a_matrix_outside_the_stored_graph_gets_its_own_ordering(calls):
    m = TriMesh.builtin("torus:24")
    n = m.n_vertices
    store = OrderingStore()
    store.register("vertices", n, lambda: edge_graph(n, m.topology.edges))
    p = store.ordering(matrix_graph(m.laplacian), nested_dissection)
    assert calls["n"] == 1
    # same size, one entry off the vertex graph: not the stale ordering
    A = m.laplacian.tolil()
    far = int(np.argmax(np.abs(m.V - m.V[0]).sum(axis=1)))
    A[0, far] = A[far, 0] = -1.0
    A[0, 0] += 1.0
    A[far, far] += 1.0
    A = A.tocsr()
    q = store.ordering(matrix_graph(A), nested_dissection)
    assert calls["n"] == 2
    assert np.array_equal(np.sort(q), np.arange(n)) and not np.array_equal(p, q)
    assert store.ordering(matrix_graph(A), nested_dissection) is q  # stored in turn
    assert calls["n"] == 2
    backend = ScipyMetis()
    backend.use_orderings(store)
    x = backend.prepare(A, pin=0).solve(_rhs(n, 2))
    r = (A @ x - _rhs(n, 2))[1:]
    assert np.linalg.norm(r) <= 1e-10 * np.linalg.norm(_rhs(n, 2))
    names = [e["name"] for e in store.report()]
    assert names == ["vertices", f"graph1:{n}"]


def test_containment_is_checked_on_the_pattern():
    G = edge_graph(4, np.array([[0, 1], [1, 2], [2, 3]]))
    assert G.nnz == 6 and G.diagonal().sum() == 0
    A = sp.csr_matrix(np.array([[2.0, -1, 0, 0], [-1, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]))
    store = OrderingStore()
    store.register("path", 4, lambda: G)
    perm = store.ordering(matrix_graph(A), lambda g: np.arange(g.shape[0])[::-1].copy())
    assert perm.tolist() == [3, 2, 1, 0] and store.report()[0]["name"] == "path"
    B = sp.csr_matrix(np.array([[1.0, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 0, 1]]))
    other = store.ordering(matrix_graph(B), lambda g: np.arange(g.shape[0]))
    assert other.tolist() == [0, 1, 2, 3]  # edge (0, 3) is not in the path graph


def test_matrix_graph_is_the_symmetrised_off_diagonal_nonzero_pattern():
    rng = np.random.default_rng(4)
    A = sp.random(60, 60, density=0.08, random_state=rng, format="csr")
    A.data[::5] = 0.0  # explicit zeros are not edges
    A = A + sp.diags(rng.uniform(1, 2, 60))
    D = A.toarray()
    want = ((D != 0) | (D.T != 0)) & ~np.eye(60, dtype=bool)
    G = matrix_graph(sp.csc_matrix(A))
    assert G.has_sorted_indices and np.array_equal(G.toarray() != 0, want)
    assert set(np.unique(G.data)) == {1}
