"""Pipeline stages §6–§9: splatting, eq. 6/7/8 solvers, reconstruction, synchronisation.

Every alternative pair is checked against the other: boundary exact vs constrained CG
(1e-6), detail closed form vs CG (1e-8), tree vs least-squares reconstruction (1e-8),
chain synchronisation vs eigenvector / SDP relaxations (never worse).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from polarinterp.errors import InputError
from polarinterp.field import decompose
from polarinterp.field.design import design_from_indices
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.boundary import interpolate_potential, lap_pinv
from polarinterp.pipeline.detail import interpolate_detail
from polarinterp.pipeline.generators import interpolate_generators
from polarinterp.pipeline.magnitudes import interpolate_magnitudes, linear_baseline
from polarinterp.pipeline.matching import Matching, match_indices
from polarinterp.pipeline.reconstruct import reconstruct_frames
from polarinterp.pipeline.splatting import splat
from polarinterp.pipeline.sync import chain_sync_angles, synchronize

TWO_PI = 2 * np.pi


def nearest(mesh: TriMesh, p) -> int:
    inner = np.flatnonzero(mesh.interior_vertices)
    return int(inner[np.argmin(np.linalg.norm(mesh.V[inner] - np.asarray(p), axis=1))])


def prepare(spec, N, s0, s1, n, k0=None, k1=None, **splat_kw):
    m = TriMesh.builtin(spec)
    d0 = design_from_indices(m, N, {nearest(m, p): i for p, i in s0}, **(k0 or {}))
    d1 = design_from_indices(m, N, {nearest(m, p): i for p, i in s1}, **(k1 or {}))
    p0, p1 = decompose(m, d0.field), decompose(m, d1.field)
    mt = match_indices(m, p0.indices, p1.indices)
    return m, d0.field, d1.field, p0, p1, splat(m, mt, n, **splat_kw)


@pytest.fixture(scope="module")
def annulus():
    return prepare(
        "annulus:12",
        1,
        [((0.7, 0, 0), 1)],
        [((-0.7, 0, 0), 1)],
        8,
        k0={"boundary": {0: -1, 1: 0}},
        k1={"boundary": {0: 0, 1: -1}},
    )


@pytest.fixture(scope="module")
def disk4():
    pts = [(0.5 * np.cos(a), 0.5 * np.sin(a), 0) for a in np.arange(4) * np.pi / 2 + np.pi / 4]
    return prepare("disk:12", 4, [(p, 1) for p in pts], [(p, -1) for p in pts], 6)


@pytest.fixture(scope="module")
def torus():
    return prepare(
        "torus:48",
        1,
        [((1.5, 0, 0.4), 1), ((1.5, 0, -0.4), -1)],
        [((-1.5, 0, 0.4), 1), ((-1.5, 0, -0.4), -1)],
        10,
    )


# ---------------------------------------------------------------- splatting
@pytest.mark.parametrize("case", ["annulus", "disk4", "torus"])
def test_splat_ends_are_the_keyframes_and_sums_hold(case, request) -> None:
    m, _, _, p0, p1, sp = request.getfixturevalue(case)
    np.testing.assert_array_equal(sp.vertex[0], p0.indices.vertex)
    np.testing.assert_array_equal(sp.vertex[-1], p1.indices.vertex)
    np.testing.assert_array_equal(sp.budget[0], p0.indices.boundary)
    np.testing.assert_array_equal(sp.budget[-1], p1.indices.boundary)
    np.testing.assert_array_equal(sp.index_sums(), p0.indices.N * m.chi)
    assert not np.any(sp.vertex[:, ~m.interior_vertices])


def test_splat_moves_at_constant_speed_along_the_path(torus) -> None:
    m, _, _, _, _, sp = torus
    for a, b, amount, path in sp.paths:
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(m.V[path], axis=0), axis=1))])
        single = Matching(
            [a],
            [b],
            np.array([amount]),
            np.array([amount]),
            np.array([[amount]]),
            np.zeros((1, 1)),
            0.0,
            "optimal",
            "test",
            0.0,
            True,
        )
        one = splat(m, single, sp.n)
        for k, t in enumerate(one.times):
            (v,) = np.flatnonzero(one.vertex[k])
            assert one.vertex[k, v] == amount
            pos = s[list(path).index(v)]
            assert abs(pos - t * s[-1]) <= np.diff(s).max() / 2 + 1e-12


def test_splat_loop_timing(annulus) -> None:
    _, _, _, _, _, sp = annulus
    # vertex -> loop arrives by τ2 = 3/4; loop -> vertex leaves at τ1 = 1/4
    for k, t in enumerate(sp.times):
        n_sing = int(np.count_nonzero(sp.vertex[k]))
        if 0 < t < 0.25 or 0.75 < t < 1:
            assert n_sing == 1
    none = splat(*_annulus_matching(annulus), sp.n, loop_times=None)
    assert np.count_nonzero(none.vertex[1]) == 2


def _annulus_matching(case):
    m, _, _, p0, p1, _ = case
    return m, match_indices(m, p0.indices, p1.indices)


def test_splat_rejects_bad_n_and_times(annulus) -> None:
    m, _, _, p0, p1, _ = annulus
    mt = match_indices(m, p0.indices, p1.indices)
    with pytest.raises(InputError):
        splat(m, mt, 0)
    with pytest.raises(InputError):
        splat(m, mt, 4, loop_times=(0.8, 0.2))


# ---------------------------------------------------------------- eq. 6
def test_boundary_schur_factor_is_built_once_per_mesh(annulus, monkeypatch) -> None:
    """eq. 6's bi-Laplacian factorisation depends on the mesh only: cached across runs."""
    m, f0, _, p0, p1, sp = annulus
    first = interpolate_potential(m, f0.N, sp, p0.psi_v, p1.psi_v, method="exact")
    built = []
    orig = type(m).factor

    def counting(self, A, pins):  # type: ignore[no-untyped-def]
        built.append(A.shape)
        return orig(self, A, pins)

    monkeypatch.setattr(type(m), "factor", counting)
    again = interpolate_potential(m, f0.N, sp, p0.psi_v, p1.psi_v, method="exact")
    cg = interpolate_potential(m, f0.N, sp, p0.psi_v, p1.psi_v, method="cg")
    assert built == []
    np.testing.assert_array_equal(first.psi_v, again.psi_v)
    assert np.abs(cg.psi_v - first.psi_v).max() < 1e-6


@pytest.mark.parametrize("case", ["annulus", "disk4"])
def test_boundary_exact_and_cg_agree(case, request) -> None:
    m, f0, _, p0, p1, sp = request.getfixturevalue(case)
    N = f0.N
    ex = interpolate_potential(m, N, sp, p0.psi_v, p1.psi_v, method="exact")
    dense = interpolate_potential(m, N, sp, p0.psi_v, p1.psi_v, method="exact", gram="dense")
    cg = interpolate_potential(m, N, sp, p0.psi_v, p1.psi_v, method="cg")
    plain = interpolate_potential(
        m, N, sp, p0.psi_v, p1.psi_v, method="cg", precondition=False, tol=1e-20
    )
    assert cg.iterations > 0
    assert np.abs(ex.psi_v - cg.psi_v).max() < 1e-6
    assert np.abs(ex.psi_v - dense.psi_v).max() < 1e-8
    assert ex.objective == pytest.approx(cg.objective, rel=1e-9)
    # Algorithm 1 without the spatial preconditioner: same problem, looser answer
    assert plain.objective >= ex.objective - 1e-9
    assert plain.objective == pytest.approx(ex.objective, rel=1e-3)
    for r in (ex, dense, cg):
        assert r.residual < 1e-9
        np.testing.assert_allclose(r.psi_v[0], p0.psi_v)
        np.testing.assert_allclose(r.psi_v[-1], p1.psi_v)
        # Δ0 ψ = K − K̄ and the prescribed loop sums
        lap = (m.laplacian @ r.psi_v.T).T
        inner = m.interior_vertices
        np.testing.assert_allclose(
            lap[:, inner], TWO_PI * sp.vertex[:, inner] / N - m.angle_defect[inner], atol=1e-9
        )
        for b, lp in enumerate(m.boundary_loops):
            np.testing.assert_allclose(
                (lap[:, lp] + m.angle_defect[lp]).sum(axis=1),
                TWO_PI * sp.budget[:, b] / N,
                atol=1e-9,
            )


def test_boundary_exact_is_optimal(annulus) -> None:
    """Perturbing the boundary curvature within the constraints only increases eq. 6."""
    m, _f0, _, p0, p1, sp = annulus
    ex = interpolate_potential(m, 1, sp, p0.psi_v, p1.psi_v)
    rng = np.random.default_rng(0)
    lp = m.boundary_loops[0]
    for _ in range(3):
        d = np.zeros(m.n_vertices)
        d[lp] = rng.normal(size=lp.size)
        d[lp] -= d[lp].mean()
        psi = ex.psi_v.copy()
        psi[3] += 1e-3 * lap_pinv(m, d)
        assert 0.5 * (np.diff(psi, axis=0) ** 2).sum() > ex.objective


def test_boundary_without_loops_is_plain_poisson(torus) -> None:
    m, _, _, p0, p1, sp = torus
    r = interpolate_potential(m, 1, sp, p0.psi_v, p1.psi_v)
    assert r.residual < 1e-9
    k = 4
    np.testing.assert_allclose(
        r.psi_v[k], lap_pinv(m, TWO_PI * sp.vertex[k] - m.angle_defect), atol=1e-10
    )


def test_boundary_n1_has_nothing_to_solve(annulus) -> None:
    m, _, _, p0, p1, _ = annulus
    sp = splat(m, match_indices(m, p0.indices, p1.indices), 1)
    r = interpolate_potential(m, 1, sp, p0.psi_v, p1.psi_v, method="cg")
    assert r.psi_v.shape == (2, m.n_vertices) and r.iterations == 0


# ---------------------------------------------------------------- eq. 7
def test_generators_cross_and_dp_not_worse_than_greedy(torus) -> None:
    m, _, _, p0, p1, sp = torus
    psi = interpolate_potential(m, 1, sp, p0.psi_v, p1.psi_v).psi_v
    res = {
        meth: interpolate_generators(
            m, 1, psi, p0.indices.generator, p1.indices.generator, method=meth
        )
        for meth in ("greedy", "dp", "fixed")
    }
    for r in res.values():
        np.testing.assert_array_equal(r.indices[0], p0.indices.generator)
        np.testing.assert_array_equal(r.indices[-1], p1.indices.generator)
        np.testing.assert_allclose(r.alpha[0], p0.alpha, atol=1e-9)
        np.testing.assert_allclose(r.alpha[-1], p1.alpha, atol=1e-9)
        assert r.objective >= r.relaxed_objective - 1e-9
    assert res["dp"].objective <= res["greedy"].objective + 1e-9
    assert res["dp"].objective <= res["fixed"].objective + 1e-9
    # the singularity pair crosses a generator: its index changes in between
    assert len({tuple(x) for x in res["dp"].indices}) > 1


def test_generators_dp_matches_brute_force() -> None:
    """On a tiny chain the DP (eq. 7's free integers) equals exhaustive search over its box."""
    m, _f0, _f1, p0, p1, sp = prepare(
        "torus:36",
        1,
        [((1.5, 0, 0.4), 1), ((1.5, 0, -0.4), -1)],
        [((-1.5, 0, 0.4), 1), ((-1.5, 0, -0.4), -1)],
        3,
    )
    psi = interpolate_potential(m, 1, sp, p0.psi_v, p1.psi_v).psi_v
    I0, I1 = p0.indices.generator, p1.indices.generator
    dp = interpolate_generators(m, 1, psi, I0, I1, method="dp", radius=1, changes="free")
    best = np.inf
    box = range(-2, 3)
    for a in itertools.product(box, repeat=2):
        for b in itertools.product(box, repeat=2):
            seq = np.array([I0, a, b, I1])
            r = _gen_objective(m, psi, seq)
            best = min(best, r)
    assert dp.objective <= best + 1e-9
    assert dp.objective == pytest.approx(_gen_objective(m, psi, dp.indices), rel=1e-9)


def _gen_objective(m: TriMesh, psi: np.ndarray, seq: np.ndarray) -> float:
    th_ex = (m.star1[:, None] * (m.d0 @ psi.T)).T
    g = m.generator_defect[None, :] + (m.generators @ th_ex.T).T
    alpha = np.linalg.solve(m.period_matrix, (TWO_PI * seq - g).T).T
    theta = th_ex + (m.harmonic @ alpha.T).T
    return 0.5 * float((np.diff(theta, axis=0) ** 2).sum())


@pytest.mark.parametrize(("n", "d"), [(2, 2), (3, 4), (40, 6), (120, 2)])
def test_chain_solve_banded_equals_dense_kkt(n: int, d: int) -> None:
    """The banded eq. 7 chain solve equals the dense solve of ``L_t ⊗ Q`` (free block)."""
    from polarinterp.pipeline.generators import _chain_solve

    rng = np.random.default_rng(n * d)
    B = rng.standard_normal((d, d))
    Q = B @ B.T + 0.1 * np.eye(d)
    m = rng.standard_normal((n, d))
    x0, xn = rng.integers(-3, 4, d), rng.integers(-3, 4, d)
    fixed = rng.random((n - 1, d)) < 0.4
    vals = np.where(fixed, np.rint(3 * rng.standard_normal((n - 1, d))), 0.0)
    got = _chain_solve(Q, m, x0, xn, fixed, vals)
    # dense reference: minimise Σ_k ½ (x_k − x_{k−1} − m_k)ᵀ Q (…) over the free entries
    seq = lambda z: np.vstack([x0, z.reshape(n - 1, d), xn])  # noqa: E731
    free = ~fixed.ravel()
    M = np.zeros((n * d, (n - 1) * d))  # jumps as a linear map of the interior entries
    for k in range(n):
        if k < n - 1:
            M[k * d : (k + 1) * d, k * d : (k + 1) * d] += np.eye(d)
        if k > 0:
            M[k * d : (k + 1) * d, (k - 1) * d : k * d] -= np.eye(d)
    c = np.diff(seq(np.where(fixed, vals, 0.0).ravel()), axis=0).ravel() - m.ravel()
    W = np.kron(np.eye(n), Q)
    Mf = M[:, free]
    ref = np.where(fixed, vals, 0.0).ravel()
    ref[free] = np.linalg.solve(Mf.T @ W @ Mf, -Mf.T @ W @ c)
    np.testing.assert_allclose(got.ravel(), ref, atol=1e-9)
    np.testing.assert_array_equal(got[fixed], vals[fixed])


def test_generators_genus0_is_empty(annulus) -> None:
    m, _, _, _p0, _p1, sp = annulus
    r = interpolate_generators(m, 1, np.zeros((sp.n + 1, m.n_vertices)), [], [])
    assert r.indices.shape == (sp.n + 1, 0)


# ---------------------------------------------------------------- eq. 8
def _smoothest_pair(spec: str, N: int, seed: int = 1):
    from polarinterp.field.design import design_smoothest

    m = TriMesh.builtin(spec)
    f0 = design_smoothest(m, N, seed=seed)
    f1 = design_smoothest(m, N, align={0: 0.3, m.n_faces // 2: 1.0}, seed=seed)
    return m, f0, f1


@pytest.mark.parametrize("spec", ["annulus:8", "torus:24", "icosphere:2"])
def test_detail_closed_form_and_cg_agree(spec: str) -> None:
    m, f0, f1 = _smoothest_pair(spec, 2)
    p0, p1 = decompose(m, f0), decompose(m, f1)
    n = 5
    t = np.arange(n + 1) / n
    psi = (1 - t)[:, None] * p0.psi_v[None] + t[:, None] * p1.psi_v[None]
    alpha = (1 - t)[:, None] * p0.alpha[None] + t[:, None] * p1.alpha[None]
    cf = interpolate_detail(m, psi, alpha, p0.psi_f, p1.psi_f, method="closed")
    cg = interpolate_detail(m, psi, alpha, p0.psi_f, p1.psi_f, method="cg")
    plain = interpolate_detail(m, psi, alpha, p0.psi_f, p1.psi_f, method="cg", preconditioner=False)
    assert plain.iterations > cg.iterations
    assert np.abs(cf.psi_f - cg.psi_f).max() < 1e-8
    assert np.abs(cf.psi_f - plain.psi_f).max() < 1e-8
    assert cf.objective == pytest.approx(cg.objective, rel=1e-10)
    np.testing.assert_allclose(cf.psi_f[0], p0.psi_f)
    np.testing.assert_allclose(cf.psi_f[-1], p1.psi_f)
    # constant along each boundary loop
    for k in range(n + 1):
        grp = m.face_group
        for gid in np.unique(grp[grp >= m.n_face_groups - m.n_boundary_loops]):
            vals = cf.psi_f[k][grp == gid]
            assert np.ptp(vals) < 1e-12


# ---------------------------------------------------------------- §9
@pytest.mark.parametrize("spec", ["annulus:8", "torus:24"])
def test_tree_and_lsq_reconstruction_agree(spec: str) -> None:
    m, f0, f1 = _smoothest_pair(spec, 4)
    p0, p1 = decompose(m, f0), decompose(m, f1)
    psi = np.stack([p0.psi_v, p1.psi_v])
    alpha = np.stack([p0.alpha, p1.alpha])
    psi_f = np.stack([p0.psi_f, p1.psi_f])
    tr = reconstruct_frames(m, 4, psi, alpha, psi_f, method="tree")
    ls = reconstruct_frames(m, 4, psi, alpha, psi_f, method="lsq")
    assert ls.residual < 1e-8
    d = np.abs(np.angle(np.exp(4j * (tr.angles - ls.angles)))) / 4
    assert d.max() < 1e-8
    # up to the global rotation, frame k is the keyframe
    for k, f in enumerate((f0, f1)):
        rot = np.angle(np.exp(4j * (f.angles - tr.angles[k])))
        assert np.ptp(np.unwrap(rot)) < 1e-8


def test_chain_sync_beats_relaxations_and_fixes_the_ends(torus) -> None:
    m, f0, f1, _p0, _p1, _ = torus
    rng = np.random.default_rng(3)
    n = 6
    t = np.linspace(0, 1, n + 1)
    angles = (1 - t)[:, None] * f0.angles + t[:, None] * f1.angles
    angles = angles + rng.uniform(-np.pi, np.pi, size=(n + 1, 1))  # scramble the rotations
    res = {
        meth: synchronize(m, 1, angles, f0.angles, f1.angles, method=meth)
        for meth in ("chain", "eigen", "sdp")
    }
    for r in res.values():
        for k, f in ((0, f0), (n, f1)):
            rot = np.angle(np.exp(1j * (r.angles[k] - f.angles)))
            assert np.abs(rot).max() < 1e-6 or np.ptp(rot) < 1e-9
    assert res["chain"].objective <= res["eigen"].objective + 1e-9
    assert res["chain"].objective <= res["sdp"].objective + 1e-6


@pytest.mark.parametrize("seed", range(8))
def test_chain_sync_angles_is_globally_optimal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 3
    c = rng.normal(size=n) + 1j * rng.normal(size=n)
    g0, gn = rng.uniform(-np.pi, np.pi, size=2)
    gamma = chain_sync_angles(c, g0, gn)
    assert gamma[0] == g0
    assert np.cos(gamma[-1] - gn) == pytest.approx(1.0)

    def value(g):
        return sum((np.exp(1j * (g[k - 1] - g[k])) * c[k - 1]).real for k in range(1, n + 1))

    grid = np.linspace(-np.pi, np.pi, 121)
    best = max(value([g0, a, b, gn]) for a in grid for b in grid)
    assert value(gamma) >= best - 1e-9


def test_magnitudes_log_linear() -> None:
    m0 = np.array([1.0, 2.0, 0.0, 1.0])
    m1 = np.array([1.0, 8.0, 2.0, 4.0])
    t = np.array([0.0, 0.5, 1.0])
    out = interpolate_magnitudes(m0, m1, t)
    np.testing.assert_array_equal(out[:, 0], 1.0)
    np.testing.assert_allclose(out[1], [1.0, 4.0, 1.0, 2.0])
    np.testing.assert_allclose(out[0], m0)
    np.testing.assert_allclose(out[2], m1)
    np.testing.assert_allclose(interpolate_magnitudes(m0, m1, t, method="linear")[1], (m0 + m1) / 2)
    with pytest.raises(InputError):
        interpolate_magnitudes(m0, m1, t, method="cubic")  # type: ignore[arg-type]


def test_linear_baseline_ends(torus) -> None:
    _, f0, f1, *_ = torus
    ang, mag = linear_baseline(f0, f1, np.array([0.0, 0.5, 1.0]))
    assert f0.angle_error(type(f0)(1, ang[0], mag[0])).max() < 1e-12
    assert f1.angle_error(type(f1)(1, ang[2], mag[2])).max() < 1e-12


def test_spread_splits_crowded_vertices(annulus) -> None:
    m, _, _, p0, p1, _ = annulus
    I = np.zeros(m.n_vertices, dtype=np.int64)
    v = int(np.flatnonzero(m.interior_vertices)[len(m.interior_vertices) // 3])
    I[v] = -3
    from polarinterp.pipeline.splatting import _spread_frame

    _spread_frame(m, I)
    assert I.sum() == -3 and np.abs(I).max() == 1 and I[v] == -1
    mt = match_indices(m, p0.indices, p1.indices)
    a, b = splat(m, mt, 6), splat(m, mt, 6, spread=True)
    np.testing.assert_array_equal(a.vertex[[0, -1]], b.vertex[[0, -1]])
    np.testing.assert_array_equal(a.index_sums(), b.index_sums())


def test_generators_accept_theta_exact(torus) -> None:
    m, _, _, p0, p1, sp = torus
    psi = interpolate_potential(m, 1, sp, p0.psi_v, p1.psi_v).psi_v
    th = (m.star1[:, None] * (m.d0 @ psi.T)).T
    a = interpolate_generators(m, 1, psi, p0.indices.generator, p1.indices.generator)
    b = interpolate_generators(
        m, 1, None, p0.indices.generator, p1.indices.generator, theta_exact=th
    )
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_allclose(a.alpha, b.alpha)
    with pytest.raises(InputError):
        interpolate_generators(m, 1, None, p0.indices.generator, p1.indices.generator)
