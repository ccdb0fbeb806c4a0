"""The face graph's ordering derived from the vertex graph's nested dissection
(polarinterp.mesh.orderings.face_ordering): a permutation, fill close to METIS's own
ordering of the face graph, the same solutions and the same designed fields, one METIS
call per mesh."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from polarinterp.field.matching import field_indices
from polarinterp.field.smoothest import connection_laplacian, design_smoothest
from polarinterp.mesh import TriMesh
from polarinterp.mesh.orderings import OrderingStore, edge_graph, face_keys, face_ordering

pymetis = pytest.importorskip("pymetis")

from polarinterp.backends.poisson_scipy import ScipyMetis, nested_dissection  # noqa: E402

MESHES = ["torus:64", "icosphere:4", "disk:30", "annulus:30", "genus2:8", "genus3:6"]


def _shuffled(spec: str, seed: int = 1) -> TriMesh:
    """``spec`` with its vertices and faces relabelled at random (and each face's
    vertices rotated): nothing may depend on the generator's numbering."""
    m = TriMesh.builtin(spec)
    rng = np.random.default_rng(seed)
    vp = rng.permutation(m.n_vertices)
    inv = np.empty_like(vp)
    inv[vp] = np.arange(vp.size)
    F = inv[m.F][rng.permutation(m.n_faces)]
    F = np.take_along_axis(F, (np.arange(3) + rng.integers(0, 3, (F.shape[0], 1))) % 3, axis=1)
    return TriMesh(m.V[vp], F)


def _derived(m: TriMesh) -> np.ndarray:
    t = m.topology
    pv = nested_dissection(edge_graph(m.n_vertices, t.edges))
    return face_ordering(m.F, t.face_edges, t.edge_faces, pv)


def _fill(A: sp.spmatrix, perm: np.ndarray) -> int:
    """``nnz(L + U)`` of SuperLU on ``A`` permuted symmetrically by ``perm`` (the way
    ``scipy-metis`` factorises)."""
    Ap = sp.csc_matrix(sp.csr_matrix(A)[perm][:, perm])
    lu = splu(Ap, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return int(lu.L.nnz + lu.U.nnz)


def _design_matrix(m: TriMesh) -> sp.csc_matrix:
    A = connection_laplacian(m, 1)
    return (A + 1e-8 * abs(A.diagonal()).max() * sp.diags(m.face_areas)).tocsc()


@pytest.mark.parametrize("spec", MESHES)
def test_a_permutation_of_the_faces(spec):
    m = _shuffled(spec)
    perm = _derived(m)
    assert perm.dtype == np.int64 and np.array_equal(np.sort(perm), np.arange(m.n_faces))


def _etree(G: sp.csr_matrix, perm: np.ndarray) -> np.ndarray:
    """Elimination tree (parent of each position, -1 for a root) of the symmetric
    pattern ``G`` ordered by ``perm`` (Liu's algorithm with path compression)."""
    n = perm.size
    pos = np.empty(n, dtype=np.int64)
    pos[perm] = np.arange(n)
    parent = np.full(n, -1, dtype=np.int64)
    ancestor = np.full(n, -1, dtype=np.int64)
    for j in range(n):
        v = perm[j]
        for i in pos[G.indices[G.indptr[v] : G.indptr[v + 1]]]:
            while i != -1 and i < j:
                nxt = ancestor[i]
                ancestor[i] = j
                if nxt == -1:
                    parent[i] = j
                i = nxt
    return parent


def _intervals(parent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DFS entry and exit times: ``u`` is an ancestor of ``v`` (or ``v``) iff
    ``tin[u] <= tin[v]`` and ``tout[v] <= tout[u]``."""
    n = parent.size
    children: list[list[int]] = [[] for _ in range(n)]
    for v in range(n):
        if parent[v] >= 0:
            children[parent[v]].append(v)
    tin, tout = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    clock = 0
    for root in np.flatnonzero(parent < 0):
        stack = [(int(root), 0)]
        while stack:
            v, k = stack.pop()
            if k == 0:
                tin[v] = clock
                clock += 1
            if k < len(children[v]):
                stack.append((v, k + 1))
                stack.append((children[v][k], 0))
            else:
                tout[v] = clock
                clock += 1
    return tin, tout


@pytest.mark.parametrize("spec", ["torus:40", "disk:20", "genus2"])
def test_adjacent_faces_have_keys_related_in_the_elimination_tree(spec):
    # the docstring's claim that makes the derived ordering a nested dissection: the
    # key vertices of two faces sharing an edge lie on one root path of the vertex
    # ordering's elimination tree
    m = _shuffled(spec, seed=3)
    t = m.topology
    GV = edge_graph(m.n_vertices, t.edges)
    pv = nested_dissection(GV)
    perm = face_ordering(m.F, t.face_edges, t.edge_faces, pv)
    pos = np.empty(m.n_vertices, dtype=np.int64)
    pos[pv] = np.arange(pv.size)
    key, P = face_keys(m.F, t.face_edges, t.edge_faces, pos)
    assert np.all(np.diff(key[perm]) >= 0)  # the faces sorted by key
    assert np.all((key == P[:, 0]) | (key == P[:, 1]))  # a vertex of the face
    tin, tout = _intervals(_etree(GV, pv))
    f, g = t.edge_faces[t.interior].T
    a, b = key[f], key[g]
    related = ((tin[a] <= tin[b]) & (tout[b] <= tout[a])) | (
        (tin[b] <= tin[a]) & (tout[a] <= tout[b])
    )
    assert related.all()
    # while the plain "earliest vertex" key breaks it at separator edges
    e = P[f, 0], P[g, 0]
    plain = ((tin[e[0]] <= tin[e[1]]) & (tout[e[1]] <= tout[e[0]])) | (
        (tin[e[1]] <= tin[e[0]]) & (tout[e[0]] <= tout[e[1]])
    )
    assert not plain.all()


@pytest.mark.parametrize("spec", MESHES)
def test_fill_close_to_metis_on_the_face_graph(spec):
    m = _shuffled(spec)
    t = m.topology
    metis = nested_dissection(edge_graph(m.n_faces, t.edge_faces[t.interior]))
    derived = _derived(m)
    A = _design_matrix(m)
    ours, theirs = _fill(A, derived), _fill(A, metis)
    assert ours <= 1.15 * theirs, (ours, theirs)


def test_median_rule_would_double_the_separators():
    # the rule's point: one of the two faces at a separator edge leaves the separator.
    # Keying every face by its median vertex instead (both faces in the separator) is
    # a valid nested dissection too, with markedly more fill
    m = _shuffled("torus:64")
    t = m.topology
    pos = np.empty(m.n_vertices, dtype=np.int64)
    pv = nested_dissection(edge_graph(m.n_vertices, t.edges))
    pos[pv] = np.arange(pv.size)
    P = np.sort(pos[m.F], axis=1)
    median = np.lexsort((P[:, 0], P[:, 2], P[:, 1]))
    A = _design_matrix(m)
    assert _fill(A, _derived(m)) < 0.8 * _fill(A, median)


@pytest.mark.parametrize("spec", ["torus:64", "genus2:8"])
def test_same_solutions_as_metis_order(spec):
    # the face Laplacian of a closed mesh (pinned face 0) and the design matrix: any
    # ordering, the same solution to rounding
    m = _shuffled(spec)
    t = m.topology
    derive, metis = ScipyMetis(), ScipyMetis()
    derive.use_orderings(OrderingStore())
    derive.orderings.register_mesh(m)
    metis.use_orderings(OrderingStore(derive=False))
    metis.orderings.register_mesh(m)
    rng = np.random.default_rng(5)
    L = (m.d1_reduced @ m.d1_reduced.T).tocsc()
    b = rng.standard_normal(m.n_faces)
    b -= b.mean()
    x, y = derive.prepare(L, pin=0).solve(b), metis.prepare(L, pin=0).solve(b)
    assert np.abs(x - y).max() <= 1e-10 * np.abs(y).max()
    A = _design_matrix(m)
    c = rng.standard_normal(m.n_faces) + 1j * rng.standard_normal(m.n_faces)
    x, y = derive.prepare(A).solve(c), metis.prepare(A).solve(c)
    assert np.abs(x - y).max() <= 1e-10 * np.abs(y).max()
    rep = {r["name"]: r for r in derive.orderings.report()}
    assert rep["faces"]["derived_from"] == "vertices" and rep["faces"]["hits"] == 1
    assert {r["name"]: r["derived_from"] for r in metis.orderings.report()} == {"faces": None}
    assert t.interior.all()


def test_one_nested_dissection_per_mesh(monkeypatch):
    calls = {"n": 0}
    original = pymetis.nested_dissection

    def counted(*args, **kwargs):
        calls["n"] += 1
        return original(*args, **kwargs)

    monkeypatch.setattr(pymetis, "nested_dissection", counted)
    m = TriMesh.builtin("torus:24")
    m._poisson = "scipy-metis"
    design_smoothest(m, 1)  # the face graph first: the vertex graph is ordered for it
    m.face_laplacian_factor  # noqa: B018 - build it
    m.laplacian_factor  # noqa: B018
    assert calls["n"] == 1
    rep = {r["name"]: r for r in m.factors.report()["orderings"]}
    assert rep["vertices"]["derived_from"] is None
    assert rep["faces"]["derived_from"] == "vertices" and rep["faces"]["hits"] == 1
    other = TriMesh.builtin("torus:24")
    other._poisson = "scipy-metis"
    other.factors.orderings.derive = False
    design_smoothest(other, 1)
    assert calls["n"] == 2  # METIS on the face graph only: the vertex graph is not needed


@pytest.mark.parametrize("spec,N", [("torus:40", 1), ("genus2", 4), ("annulus", 1)])
def test_the_same_designed_fields(spec, N):
    fields = {}
    for derive in (True, False):
        m = TriMesh.builtin(spec)
        m._poisson = "scipy-metis"
        m.factors.orderings.derive = derive
        free = design_smoothest(m, N, seed=2)
        fixed = design_smoothest(m, N, {0: 0.3, m.n_faces // 2: 1.1})
        fields[derive] = (m, free, fixed)
    m = fields[True][0]
    for a, b in zip(fields[True][1:], fields[False][1:], strict=True):
        wa, wb = a.complex() ** N, b.complex() ** N
        assert np.abs(wa - wb).max() <= 1e-10
        ia, ib = field_indices(m, a)[1], field_indices(m, b)[1]
        assert np.array_equal(ia.vertex, ib.vertex)
        assert np.array_equal(ia.generator, ib.generator)
        assert np.array_equal(ia.boundary, ib.boundary)
