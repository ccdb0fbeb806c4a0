"""Per-run hot paths against the code they replaced (bit for bit).

Each ``_ref`` below is the earlier implementation, kept verbatim; the current one must
give the same bits (``assert_array_equal`` on the float64 arrays, and equal ``-0.0``
signs) on generated meshes with and without boundary, for one frame and for many.
"""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.mesh import TriMesh
from tests.meshes import generated


def _same_bits(a: np.ndarray, b: np.ndarray) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))


def _interior_rotation_ref(mesh: TriMesh, connection, psi_f):  # the all-frames product
    from polarinterp.numerics.legalize import _structure

    st = _structure(mesh)
    g = np.atleast_2d(connection)
    psi = np.ascontiguousarray(np.atleast_2d(psi_f).T)
    th = np.ascontiguousarray(np.asarray(st.d1T_in @ psi).T)
    th += np.take(g, st.inner_idx, axis=1)
    return th


@pytest.mark.parametrize("name", ["annulus", "torus", "genus2", "disk"])
@pytest.mark.parametrize("k", [1, 3, 17])
def test_interior_rotation_equals_the_all_frames_product(name: str, k: int) -> None:
    from polarinterp.numerics.legalize import interior_rotation

    mesh = generated(name)
    rng = np.random.default_rng(k)
    g = rng.normal(0.0, 0.3, (k, mesh.n_edges))
    psi = rng.normal(0.0, 0.3, (k, mesh.n_faces))
    psi[0, : mesh.n_faces // 3] = 0.0  # zero rows of the product: 0.0, never -0.0
    got = interior_rotation(mesh, g, psi)
    assert got.flags.c_contiguous
    _same_bits(got, _interior_rotation_ref(mesh, g, psi))
    # a view (rows picked by fancy index, a sliced array) and a 1-d frame
    _same_bits(interior_rotation(mesh, g[::2], psi[::2]),
               _interior_rotation_ref(mesh, g[::2], psi[::2]))  # fmt: skip
    _same_bits(interior_rotation(mesh, g[0], psi[0]), _interior_rotation_ref(mesh, g[0], psi[0]))


def _lap_pinv_ref(mesh: TriMesh, rhs):  # masked rows, whether or not there are ears
    keep = ~mesh.ears
    b = np.array(rhs, dtype=float, copy=True)
    b[~keep] = 0.0
    b[keep] -= b[keep].mean(axis=0)
    psi = mesh.laplacian_factor.solve(b)
    psi[keep] -= psi[keep].mean(axis=0)
    return psi


@pytest.mark.parametrize("name", ["torus", "genus2", "icosphere:3", "annulus"])
def test_lap_pinv_equals_the_masked_rows_code(name: str) -> None:
    from polarinterp.plugins.boundary_optimizer import lap_pinv

    mesh = generated(name)
    rng = np.random.default_rng(5)
    X = rng.normal(0.0, 1.0, (9, mesh.n_vertices))
    for rhs in (X[0], X.T, np.ascontiguousarray(X.T), X[:1].T):  # 1-d, F and C order
        _same_bits(lap_pinv(mesh, rhs), _lap_pinv_ref(mesh, rhs))


@pytest.mark.parametrize("name", ["torus", "annulus", "genus3"])
def test_rows_product_equals_scipys_all_rows_product(name: str) -> None:
    from polarinterp.numerics.rows import rows_product as _rows_product

    mesh = generated(name)
    X = np.random.default_rng(7).normal(0.0, 1.0, (11, mesh.n_vertices))
    X[3] = 0.0
    for A in (mesh.laplacian, mesh.laplacian.tocsr()):  # CSC as the mesh holds it, and CSR
        _same_bits(_rows_product(A, X), (A @ X.T).T)
        _same_bits(_rows_product(A, X[::3]), (A @ X[::3].T).T)


def _chain_terms_ref(mesh: TriMesh, problem):  # θ_ex copied, the all-frames product
    from polarinterp.plugins.generator_solver import TWO_PI, _Chain

    from polarinterp.stages.frames import frame_blocks

    N = problem.N
    n = len(problem.theta_exact) - 1
    ng = 2 * mesh.genus
    I0 = np.asarray(problem.indices_start, dtype=np.int64).reshape(ng)
    I1 = np.asarray(problem.indices_end, dtype=np.int64).reshape(ng)
    C = (
        np.zeros((n + 1, ng), dtype=np.int64)
        if problem.crossings is None
        else np.rint(np.asarray(problem.crossings)).astype(np.int64).reshape(n + 1, ng)
    )
    Hm = mesh.harmonic
    Pinv = np.linalg.inv(mesh.period_matrix)
    A = (TWO_PI / N) * (Hm @ Pinv)
    Q = A.T @ A
    g = np.empty((n + 1, ng))
    m = np.empty((n, ng))
    const = 0.0
    u_prev = None
    for k0, k1 in frame_blocks(problem.theta_exact):
        theta_ex = np.array(problem.theta_exact[k0:k1], dtype=float, copy=True)
        theta_ex[:, ~mesh.interior_edges] = 0.0
        gb = mesh.generator_defect[None, :] + (mesh.generators @ theta_ex.T).T  # (b, 2g)
        u = theta_ex - (Hm @ (Pinv @ gb.T)).T
        du = np.diff(u if u_prev is None else np.vstack([u_prev, u]), axis=0)
        mb = -np.linalg.solve(Q, A.T @ du.T).T
        const += 0.5 * float(((du + mb @ A.T) ** 2).sum())
        g[k0:k1] = gb
        m[k0 - (u_prev is not None) : k1 - 1] = mb
        u_prev = u[-1:]
    return _Chain(Q=Q, m=m - np.diff(C, axis=0), const=const, g=g, Pinv=Pinv, J0=I0,
                  J1=I1 - C[n], C=C)  # fmt: skip


@pytest.mark.parametrize("name", ["torus", "genus2", "genus3"])
@pytest.mark.parametrize("crossings", [False, True])
def test_chain_terms_equal_the_copied_all_frames_code(name: str, crossings: bool) -> None:
    from polarinterp.plugins.generator_solver import chain_terms

    from polarinterp.numerics.connection import exact_connection
    from polarinterp.stages import GeneratorProblem

    mesh = generated(name)
    rng = np.random.default_rng(8)
    n, ng = 7, 2 * mesh.genus
    psi = np.cumsum(rng.normal(scale=0.5, size=(n + 1, mesh.n_vertices)), axis=0)
    ends = rng.integers(-3, 4, size=(2, ng)).astype(np.int64)
    cross = rng.integers(-1, 2, size=(n + 1, ng)) if crossings else None
    prob = GeneratorProblem(N=3, times=np.arange(n + 1) / n,
                            theta_exact=exact_connection(mesh, psi), indices_start=ends[0],
                            indices_end=ends[1], crossings=cross)  # fmt: skip
    got, ref = chain_terms(mesh, prob), _chain_terms_ref(mesh, prob)
    for f in ("Q", "m", "g", "Pinv", "J0", "J1", "C"):
        np.testing.assert_array_equal(getattr(got, f), getattr(ref, f))
        if getattr(ref, f).dtype == float:
            _same_bits(getattr(got, f), getattr(ref, f))
    assert got.const == ref.const


def _heat_gradient_ref(V, F):  # heat_operators' G by COO -> CSR, its L from that G
    import scipy.sparse as sp

    nV, nF = V.shape[0], F.shape[0]
    x = V[F]
    cr = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    dbl = np.linalg.norm(cr, axis=1)
    ok = dbl > 1e-300
    N = np.zeros_like(cr)
    N[ok] = cr[ok] / dbl[ok, None]
    inv = np.where(ok, 1.0 / np.where(ok, dbl, 1.0), 0.0)
    vals = np.empty((nF, 3, 3))
    for i in range(3):
        e = x[:, (i + 2) % 3] - x[:, (i + 1) % 3]
        vals[:, :, i] = np.cross(N, e) * inv[:, None]
    rows = np.repeat(np.arange(3 * nF), 3)
    cols = np.repeat(F[:, None, :], 3, axis=1).reshape(-1)
    G = sp.csr_matrix((vals.reshape(-1), (rows, cols)), shape=(3 * nF, nV))
    area3 = np.repeat(0.5 * dbl, 3)
    L = (G.T @ sp.diags(area3) @ G).tocsr()
    return G, ((L + L.T) * 0.5).tocsr()


def _same_csr(A, B) -> None:
    assert A.shape == B.shape and A.indices.dtype == B.indices.dtype
    assert A.indptr.dtype == B.indptr.dtype
    np.testing.assert_array_equal(A.indptr, B.indptr)
    np.testing.assert_array_equal(A.indices, B.indices)
    _same_bits(A.data, B.data)


@pytest.mark.parametrize("name", ["torus", "disk", "genus2", "icosphere:3"])
def test_heat_operators_gradient_equals_the_coo_construction(name: str) -> None:
    from polarinterp.backends.geodesic_heat_native import heat_operators

    mesh = generated(name)
    V, F = np.asarray(mesh.V, dtype=float), np.asarray(mesh.F)
    F = np.roll(F, 1, axis=1) if name == "disk" else F  # other corner orders as well
    G, _, L, _ = heat_operators(V, F)
    Gr, Lr = _heat_gradient_ref(V, F)
    _same_csr(G, Gr)
    _same_csr(L, Lr)
    # a degenerate face (zero rows of G, kept as stored zeros) on a copy of the mesh
    V2 = V.copy()
    V2[F[0, 2]] = V2[F[0, 0]]
    G2, _, L2, _ = heat_operators(V2, F)
    Gr2, Lr2 = _heat_gradient_ref(V2, F)
    _same_csr(G2, Gr2)
    _same_csr(L2, Lr2)


def _exact_connection_ref(mesh: TriMesh, psi_v):  # scipy's all-frames product, transposed
    psi = np.asarray(psi_v, dtype=float)
    theta = (mesh.star1[:, None] * (mesh.d0 @ np.atleast_2d(psi).T)).T
    theta[:, ~mesh.interior_edges] = 0.0
    return theta[0] if psi.ndim == 1 else theta


def _smooth_connection_ref(mesh: TriMesh, psi_v, alpha):
    g = np.atleast_2d(_exact_connection_ref(mesh, psi_v))
    a = np.atleast_2d(np.asarray(alpha, dtype=float))
    if a.shape[1]:
        g = g + (mesh.harmonic @ a.T).T
        g[:, ~mesh.interior_edges] = 0.0
    return g[0] if np.ndim(psi_v) == 1 else g


@pytest.mark.parametrize("name", ["torus", "annulus", "genus2", "disk"])
def test_connections_equal_the_all_frames_products_in_c_order(name: str) -> None:
    from polarinterp.numerics.connection import exact_connection, smooth_connection

    mesh = generated(name)
    rng = np.random.default_rng(9)
    k, ng = 19, 2 * mesh.genus
    psi = rng.normal(0.0, 0.5, (k, mesh.n_vertices))
    psi[2] = 0.0  # a zero frame: 0.0, never -0.0
    alpha = rng.normal(0.0, 0.5, (k, ng))
    for p, a in ((psi, alpha), (psi[::3], alpha[::3]), (psi[0], alpha[0])):
        got, ref = exact_connection(mesh, p), _exact_connection_ref(mesh, p)
        _same_bits(got, ref)
        assert got.flags.c_contiguous
        got, ref = smooth_connection(mesh, p, a), _smooth_connection_ref(mesh, p, a)
        _same_bits(got, ref)
        assert got.flags.c_contiguous


def test_column_blocks_cover_the_columns_once() -> None:
    from polarinterp.numerics.rows import BLOCK_BYTES, column_blocks

    for m, k in ((0, 3), (1, 1), (511, 16), (150_000, 16), (10_000, 4096)):
        cs = list(column_blocks(m, k))
        assert np.array_equal(np.concatenate([np.arange(m)[c] for c in cs] or [[]]), np.arange(m))
        assert all(c.stop - c.start >= min(512, m) for c in cs[:-1])
        assert all((c.stop - c.start) * 8 * k <= max(BLOCK_BYTES, 512 * 8 * k) for c in cs)
