"""Vectorised hot paths against the per-item loops they replaced (exact equality).

The splatter places every transfer in all frames at once
(:func:`polarinterp.numerics.subedge.sub_edge_positions`); here the per-frame loop it
replaced is the reference, on meshes with boundary loops (loop sites, waiting frames,
paths over boundary vertices) and without.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from polarinterp.plugins.splatter import _place, _window

from polarinterp.mesh import TriMesh
from polarinterp.numerics.geodesics import site_geodesics
from polarinterp.numerics.patch_qp import patch_system
from polarinterp.numerics.subedge import sub_edge_position, sub_edge_positions
from tests.meshes import generated


def _edge_ref(mesh: TriMesh, a: int, b: int) -> int:
    E = mesh.topology.edges
    lo, hi = min(a, b), max(a, b)
    (i,) = np.flatnonzero((E[:, 0] == lo) & (E[:, 1] == hi))
    return int(i)


def _position_ref(mesh, path, arc, position):  # the scalar code the vector one replaced
    snap = int(np.argmin(np.abs(arc - position)))
    vertex = int(path[snap])
    if path.size < 2:
        return vertex, -1, 0.0
    j = int(np.clip(np.searchsorted(arc, position, side="right") - 1, 0, path.size - 2))
    length = float(arc[j + 1] - arc[j])
    if length <= 0.0:
        return vertex, -1, 0.0
    lam = float(np.clip((position - arc[j]) / length, 0.0, 1.0))
    mu = lam if snap == j else lam - 1.0
    p, q = int(path[j]), int(path[j + 1])
    if mu == 0.0 or p == q:
        return vertex, -1, 0.0
    if mesh.topology.vertex_loop[p] >= 0 and mesh.topology.vertex_loop[q] >= 0:
        return vertex, -1, 0.0  # along a loop (an edge to a loop carries flow)
    return vertex, _edge_ref(mesh, p, q), mu * (1.0 if q > p else -1.0)


def _place_ref(mesh, times, a, b, amount, path, s, lt, vertex, budget, flows):
    n = times.size - 1
    vloop = mesh.topology.vertex_loop
    length = float(s[-1])
    ta, tb = _window(a, b, lt)
    for k, t in enumerate(times):
        if k == 0:
            where = a if a[0] == "loop" else int(path[0])
        elif k == n:
            where = b if b[0] == "loop" else int(path[-1])
        elif t < ta and a[0] == "loop":
            where = a
        elif t > tb and b[0] == "loop":
            where = b
        else:
            u = min(max((t - ta) / (tb - ta), 0.0), 1.0)
            where, edge, f = _position_ref(mesh, path, s, u * length)
            if edge >= 0:  # snapped to a loop's vertex too: entering or leaving it
                flows.append((k, edge, amount * f, where))
        if isinstance(where, tuple):
            budget[k, where[1]] += amount
        elif vloop[where] >= 0:
            budget[k, vloop[where]] += amount
        else:
            vertex[k, where] += amount


def _sites(mesh: TriMesh, rng: np.random.Generator, k: int) -> list[tuple[str, int]]:
    inner = np.flatnonzero(mesh.interior_vertices)
    out = [("vertex", int(v)) for v in rng.choice(inner, size=k, replace=False)]
    out += [("loop", b) for b in range(mesh.n_boundary_loops)]
    return out


@pytest.mark.parametrize("name", ["annulus", "disk", "torus"])
@pytest.mark.parametrize("n", [1, 2, 7, 20])
def test_place_all_frames_at_once_equals_the_frame_loop(name: str, n: int) -> None:
    mesh = TriMesh.builtin(name)
    rng = np.random.default_rng(3)
    sites = _sites(mesh, rng, 6)
    sg = site_geodesics(mesh, None)
    times = np.arange(n + 1) / n
    nV, nB = mesh.n_vertices, mesh.n_boundary_loops
    checked = 0
    for a in sites:
        for b in sites:
            if a == b:
                continue
            path = np.asarray(sg.path(a, b), dtype=np.int64)
            seg = np.linalg.norm(np.diff(mesh.V[path], axis=0), axis=1) if path.size > 1 else []
            s = np.concatenate([[0.0], np.cumsum(seg)])  # arc length (the splatter's pace: arc)
            for lt, amount in (((0.25, 0.75), 1), ((0.0, 1.0), -2)):
                got = (np.zeros((n + 1, nV), np.int64), np.zeros((n + 1, nB), np.int64), [])
                ref = (np.zeros((n + 1, nV), np.int64), np.zeros((n + 1, nB), np.int64), [])
                _place(mesh, times, a, b, amount, path, s, lt, *got)
                _place_ref(mesh, times, a, b, amount, path, s, lt, *ref)
                np.testing.assert_array_equal(got[0], ref[0])
                np.testing.assert_array_equal(got[1], ref[1])
                assert got[2] == ref[2]  # same flows, same order, bit for bit
                checked += len(ref[2])
    assert checked > 0 or n == 1  # sub-edge flows were compared


@pytest.mark.parametrize("name", ["annulus", "torus"])
def test_sub_edge_positions_equal_the_scalar_rule(name: str) -> None:
    mesh = TriMesh.builtin(name)
    rng = np.random.default_rng(5)
    sg = site_geodesics(mesh, None)
    sites = _sites(mesh, rng, 5)
    for a, b in itertools.pairwise(sites):
        path = np.asarray(sg.path(a, b), dtype=np.int64)
        seg = np.linalg.norm(np.diff(mesh.V[path], axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        pos = np.concatenate([rng.uniform(0, arc[-1], 40), arc, [0.0, arc[-1]]])
        v, e, f = sub_edge_positions(mesh, path, arc, pos)
        for i, x in enumerate(pos):
            assert (int(v[i]), int(e[i]), float(f[i])) == _position_ref(mesh, path, arc, x)
            assert sub_edge_position(mesh, path, arc, x) == _position_ref(mesh, path, arc, x)


def test_sub_edge_positions_reject_a_path_that_is_not_an_edge_path() -> None:
    mesh = TriMesh.builtin("torus")
    E = mesh.topology.edges
    a = int(E[0, 0])
    far = int(np.argmax(np.linalg.norm(mesh.V - mesh.V[a], axis=1)))
    with pytest.raises(ValueError, match="not joined by an edge"):
        sub_edge_positions(mesh, np.array([a, far]), np.array([0.0, 1.0]), np.array([0.3]))


def _patch_system_ref(st, theta, bound, C, P):  # the scipy slicing and stacking replaced
    D = st.d1T[C][:, P]
    rows, lo, hi = [D], [-bound[C] - theta[C]], [bound[C] - theta[C]]
    if st.G.shape[0]:
        GD = (st.G[:, C] @ D).tocsr()
        GD.eliminate_zeros()
        keep = np.flatnonzero(np.diff(GD.indptr) > 0)
        if keep.size:
            rows.append(GD[keep])
            lo.append(np.zeros(keep.size))
            hi.append(np.zeros(keep.size))
    A = sp.csr_matrix(sp.vstack(rows).tocsc())
    lo, hi = np.concatenate(lo), np.concatenate(hi)
    eq = lo == hi
    Ain = A[~eq]
    Acl = sp.vstack([A[eq], Ain, -Ain]).tocsc()
    Acl.sort_indices()
    return Acl, np.concatenate([hi[eq], hi[~eq], -lo[~eq]]), int(eq.sum()), 2 * int((~eq).sum())


@pytest.mark.parametrize("name", ["annulus", "torus", "genus2", "icosphere:3"])
def test_patch_qp_assembly_equals_the_scipy_construction(name: str) -> None:
    from polarinterp.numerics import legalize as lg

    mesh = generated(name)
    st = lg._structure(mesh)
    rng = np.random.default_rng(11)
    theta = np.where(st.inner, rng.normal(0.0, 0.5, mesh.n_edges), 0.0)
    bound = np.full(mesh.n_edges, 0.7)
    eq_rows = 0
    for frac in (0.05, 0.3, 1.0):  # patches of a few faces up to the whole mesh
        inP = rng.random(mesh.n_faces) < frac
        P = np.flatnonzero(inP)
        touch = st.inner & ((inP[st.ef0] & st.has0) | (inP[st.ef1] & st.has1))
        C = np.flatnonzero(touch)
        if frac < 1.0:  # any edge set: also one the generator constraints see
            gens = sp.csr_matrix(mesh.generators)
            cyc = gens.indices[: gens.indptr[1]] if gens.shape[0] else np.zeros(0, int)
            C = np.union1d(C[rng.random(C.size) < 0.5], cyc)
            C = C[st.inner[C]]
        A, b, n_eq, n_in = patch_system(st.d1T, st.G, theta, bound, C, P)
        R, rb, r_eq, r_in = _patch_system_ref(st, theta, bound, C, P)
        assert (n_eq, n_in) == (r_eq, r_in)
        eq_rows += n_eq
        assert A.shape == R.shape and (A != R).nnz == 0
        np.testing.assert_array_equal(A.indptr, R.indptr)
        np.testing.assert_array_equal(A.indices, R.indices)
        np.testing.assert_array_equal(A.data, R.data)
        np.testing.assert_array_equal(b, rb)
    assert (eq_rows > 0) == (mesh.genus > 0)  # generator constraints compared too


@pytest.mark.parametrize("name", ["annulus", "torus"])
def test_interior_excess_equals_rotation_excess(name: str) -> None:
    from polarinterp.numerics.legalize import interior_excess, rotation_excess

    mesh = generated(name)
    rng = np.random.default_rng(2)
    g = rng.normal(0.0, 0.3, (4, mesh.n_edges))
    psi = rng.normal(0.0, 0.3, (4, mesh.n_faces))
    ref = rotation_excess(mesh, 4, g + (mesh.d1.T @ psi.T).T)
    np.testing.assert_array_equal(interior_excess(mesh, 4, g, psi), ref)


def _descent_ref(G, d, source, target):  # the numpy-per-step walk replaced
    from polarinterp.backend_kinds.geodesic import dijkstra_path

    rev, seen, v = [int(target)], {int(target)}, int(target)
    while v != source:
        nb = G.indices[G.indptr[v] : G.indptr[v + 1]]
        ln = G.data[G.indptr[v] : G.indptr[v + 1]]
        if source in nb:
            rev.append(int(source))
            break
        drop = (d[v] - d[nb]) / ln
        ok = (d[nb] < d[v]) & np.fromiter((int(u) not in seen for u in nb), bool, nb.size)
        if not ok.any():
            rev.extend(int(u) for u in dijkstra_path(G, v, source)[1:])
            break
        v = int(nb[np.flatnonzero(ok)[np.argmax(drop[ok])]])
        rev.append(v)
        seen.add(v)
    return np.asarray(rev[::-1], dtype=np.int64)


@pytest.mark.parametrize("name", ["annulus", "torus", "icosphere:3"])
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_descent_path_equals_the_numpy_walk(name: str, noise: float) -> None:
    from polarinterp.backend_kinds.geodesic import descent_path, edge_graph

    mesh = generated(name)
    G = edge_graph(mesh.V, mesh.F)
    rng = np.random.default_rng(7)
    fallbacks = 0
    for source in rng.choice(mesh.n_vertices, 6, replace=False):
        d = np.linalg.norm(mesh.V - mesh.V[source], axis=1)  # ties on symmetric meshes
        d = d * (1.0 + noise * rng.random(d.size))  # noise: local minima, Dijkstra tails
        trees: dict = {}
        for target in rng.choice(mesh.n_vertices, 8, replace=False):
            ref = _descent_ref(G, d, int(source), int(target))
            np.testing.assert_array_equal(descent_path(G, d, int(source), int(target)), ref)
            got = descent_path(G, d, int(source), int(target), trees)  # kept fallback trees
            np.testing.assert_array_equal(got, ref)
        fallbacks += len(trees)
    if noise:
        assert fallbacks > 0  # the Dijkstra tails (and their kept trees) were exercised


def _patch_qp_ref(w, A, b, n_eq, n_in):
    """The patch QP from Clarabel's stacked ``(A, b)``: active set, else Clarabel."""
    from polarinterp.numerics import legalize as lg
    from polarinterp.numerics.active_set import solve_active_set

    A = sp.csr_matrix(A)
    m = n_in // 2
    D = A[n_eq : n_eq + m]
    D.sort_indices()
    E = A[:n_eq].tocoo() if n_eq else None
    sol = solve_active_set(w, D, -b[n_eq + m :], b[n_eq : n_eq + m], E)
    return sol[0] if sol is not None else lg._qp(w, A.tocsc(), b, n_eq, n_in)


def _legal_correction_ref(mesh, theta, bound, rings, whole_mesh=False):
    """The whole-mesh patch growth and checks the local ones replaced."""
    from polarinterp.numerics import legalize as lg

    st = lg._structure(mesh)
    inner = st.inner
    bound = np.broadcast_to(np.asarray(bound, dtype=float), (mesh.n_edges,))
    bad = np.flatnonzero(inner & (np.abs(theta) > bound))
    if bad.size == 0:
        return np.zeros(mesh.n_faces)
    cap, loop_cap = st.caps(bound)
    circ = st.d0T @ np.where(inner, theta, 0.0)
    if np.any(np.abs(circ[st.iv]) > cap[st.iv] * (1.0 + 1e-9)):
        return None
    for (lp, _), c in zip(st.loops, loop_cap, strict=True):
        if abs(circ[lp].sum()) > c * (1.0 + 1e-9):
            return None
    mark = np.zeros(mesh.n_vertices, dtype=bool)
    mark[mesh.topology.edges[bad].reshape(-1)] = True
    grown = 0
    for r in [*rings, None] if whole_mesh else list(rings):
        if r is None:
            P, C = np.arange(mesh.n_faces), st.inner_idx
        else:
            for _ in range(r - grown):
                mark |= (st.adj @ mark.astype(np.float64)) > 0
            grown = r
            inP = mark[st.F].any(axis=1)
            P = np.flatnonzero(inP)
            C = np.flatnonzero(inner & ((inP[st.ef0] & st.has0) | (inP[st.ef1] & st.has1)))
        A, b, n_eq, n_in = _patch_system_ref(st, theta, bound, C, P)
        beta_p = _patch_qp_ref(st.areas[P], A, b, n_eq, n_in)
        if beta_p is None:
            continue
        beta = np.zeros(mesh.n_faces)
        beta[P] = beta_p
        if np.all(np.abs((theta + st.d1T @ beta)[inner]) <= bound[inner] + 1e-6):
            return beta
    return None


@pytest.mark.parametrize("name", ["annulus", "torus", "icosphere:3"])
def test_local_patches_equal_the_whole_mesh_growth(name: str) -> None:
    from polarinterp.field import decompose
    from polarinterp.field.design import design_smoothest
    from polarinterp.numerics.connection import smooth_connection
    from polarinterp.numerics.legalize import legal_correction

    mesh = generated(name)
    p = decompose(mesh, design_smoothest(mesh, 4, seed=0))
    g = smooth_connection(mesh, p.psi_v, p.alpha)
    rng = np.random.default_rng(4)
    lim = np.pi / 4
    outcomes = set()
    for amp, nspikes, frac in ((1.6, 1, 0.95), (1.3, 3, 0.95), (2.5, 2, 0.6), (1.6, 1, 0.01)):
        spike = np.zeros(mesh.n_faces)
        spike[rng.choice(mesh.n_faces, nspikes, replace=False)] = amp * lim
        theta = g + mesh.d1.T @ (p.psi_f + spike)
        theta[~mesh.interior_edges] = 0.0
        for rings, whole in (((2, 4, 8, 16), False), ((1,), True)):
            got = legal_correction(mesh, theta, frac * lim, rings, whole_mesh=whole)
            ref = _legal_correction_ref(mesh, theta, frac * lim, rings, whole_mesh=whole)
            assert (got is None) == (ref is None)
            outcomes.add(got is None)
            if got is not None:
                np.testing.assert_array_equal(got, ref)
    assert False in outcomes  # corrections were compared (refusals where they occur)
