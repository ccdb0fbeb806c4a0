"""BoundaryOptimizer (§6.2, eq. 6, ``polarinterp/plugins/boundary_optimizer.py``).

The two implementations solve the same problem: ``exact`` (sine transform + one KKT, with
the Schur or the dense Gram treatment) and ``cg`` (Appendix A) agree to 1e-6.
"""

from __future__ import annotations

import numpy as np
import pytest
from polarinterp.plugins.boundary_optimizer import lap_pinv

from tests.pipeline_helpers import case, match, potentials, splat_matching

TWO_PI = 2 * np.pi


def test_boundary_schur_factor_is_built_once_per_mesh(monkeypatch) -> None:
    """eq. 6's bi-Laplacian factorisation depends on the mesh only: cached across runs."""
    c = case("annulus")
    m, N, p0, p1, sp = c.mesh, c.f0.N, c.p0, c.p1, c.schedule
    first = potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact", gram="schur")
    built = []
    orig = type(m).factor

    def counting(self, A, pins):  # type: ignore[no-untyped-def]
        built.append(A.shape)
        return orig(self, A, pins)

    monkeypatch.setattr(type(m), "factor", counting)
    again = potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact", gram="schur")
    cg = potentials(m, N, sp, p0.psi_v, p1.psi_v, "cg")
    assert built == []
    auto = potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact")  # dense here (few vertices)
    assert np.abs(auto.psi_v - first.psi_v).max() < 1e-6
    np.testing.assert_array_equal(first.psi_v, again.psi_v)
    assert np.abs(cg.psi_v - first.psi_v).max() < 1e-6


@pytest.mark.parametrize("name", ["annulus", "disk4"])
def test_boundary_exact_and_cg_agree(name: str) -> None:
    c = case(name)
    m, p0, p1, sp = c.mesh, c.p0, c.p1, c.schedule
    N = c.f0.N
    ex = potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact")
    dense = potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact", gram="dense")
    cg = potentials(m, N, sp, p0.psi_v, p1.psi_v, "cg")
    plain = potentials(m, N, sp, p0.psi_v, p1.psi_v, "cg", precondition=False, tol=1e-20)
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
            lap[:, inner],
            TWO_PI * sp.vertex_indices[:, inner] / N - m.angle_defect[inner],
            atol=1e-9,
        )
        for b, lp in enumerate(m.boundary_loops):
            np.testing.assert_allclose(
                (lap[:, lp] + m.angle_defect[lp]).sum(axis=1),
                TWO_PI * sp.boundary_budget[:, b] / N,
                atol=1e-9,
            )


def test_boundary_exact_is_optimal() -> None:
    """Perturbing the boundary curvature within the constraints only increases eq. 6."""
    c = case("annulus")
    m, p0, p1, sp = c.mesh, c.p0, c.p1, c.schedule
    ex = potentials(m, 1, sp, p0.psi_v, p1.psi_v)
    rng = np.random.default_rng(0)
    lp = m.boundary_loops[0]
    for _ in range(3):
        d = np.zeros(m.n_vertices)
        d[lp] = rng.normal(size=lp.size)
        d[lp] -= d[lp].mean()
        psi = ex.psi_v.copy()
        psi[3] += 1e-3 * lap_pinv(m, d)
        assert 0.5 * (np.diff(psi, axis=0) ** 2).sum() > ex.objective


def test_boundary_without_loops_is_plain_poisson() -> None:
    c = case("torus")
    m, p0, p1, sp = c.mesh, c.p0, c.p1, c.schedule
    r = potentials(m, 1, sp, p0.psi_v, p1.psi_v)
    assert r.residual < 1e-9
    k = 4
    np.testing.assert_allclose(
        r.psi_v[k], lap_pinv(m, TWO_PI * sp.vertex_indices[k] - m.angle_defect), atol=1e-10
    )


def test_boundary_n1_has_nothing_to_solve() -> None:
    c = case("annulus")
    m, p0, p1 = c.mesh, c.p0, c.p1
    sp = splat_matching(m, *match(m, p0.indices, p1.indices), 1)
    r = potentials(m, 1, sp, p0.psi_v, p1.psi_v, "cg")
    assert r.psi_v.shape == (2, m.n_vertices) and r.iterations == 0


def _gram_pieces(m):  # type: ignore[no-untyped-def]
    """``bverts``, ``M``, ``Mᵀ`` and ``G`` of eq. 6 on mesh ``m`` (as ``potentials`` forms them)."""
    bverts = np.flatnonzero(m.topology.boundary_vertex_mask & ~m.ears)
    nb = bverts.size

    def M_apply(X: np.ndarray) -> np.ndarray:
        b = np.zeros((m.n_vertices, X.shape[1]))
        b[bverts] = X
        return lap_pinv(m, b)

    def MT_apply(W: np.ndarray) -> np.ndarray:
        return lap_pinv(m, W)[bverts]

    def G(y: np.ndarray) -> np.ndarray:
        return MT_apply(M_apply(y.reshape(nb, 1))).ravel()

    return bverts, M_apply, MT_apply, G


def test_gram_inverse_of_ones_closed_form_is_the_cg_solution(monkeypatch) -> None:
    """``h = G⁻¹ 1`` from one bi-Laplacian solve (and one refinement) solves ``G h = 1``
    as CG does; forcing the CG fallback gives the same ``h``."""
    import scipy.sparse.linalg as spla
    from polarinterp.plugins import boundary_optimizer as bo

    m = case("annulus").mesh
    bverts, M_apply, MT_apply, G = _gram_pieces(m)
    nb = bverts.size
    schur = bo._schur_preconditioner(m, bverts, shift=False)
    h = bo._gram_inverse_of_ones(M_apply, MT_apply, m, bverts, schur)
    assert np.abs(G(h) - 1.0).max() <= bo.GRAM_ONES_TOL
    pc = bo._schur_preconditioner(m, bverts)
    op = spla.LinearOperator((nb, nb), matvec=G, dtype=float)
    M = spla.LinearOperator((nb, nb), matvec=lambda y: pc(y.reshape(nb, 1)).ravel(), dtype=float)
    ref, info = spla.cg(op, np.ones(nb), rtol=1e-14, atol=0.0, maxiter=500, M=M)
    assert info == 0
    np.testing.assert_allclose(h, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    # the dense Gram matrix's solve: the same h
    Gd = np.column_stack([G(e) for e in np.eye(nb)])
    np.testing.assert_allclose(h, np.linalg.solve(Gd, np.ones(nb)), rtol=1e-7,
                               atol=1e-7 * np.abs(ref).max())  # fmt: skip
    monkeypatch.setattr(bo, "GRAM_ONES_TOL", -1.0)  # the refined h never passes: CG finishes
    fallback = bo._gram_inverse_of_ones(M_apply, MT_apply, m, bverts, schur)
    np.testing.assert_allclose(fallback, h, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("name", ["annulus", "disk4"])
def test_boundary_with_sub_edge_flow_schur_dense_and_cg_agree(name: str) -> None:
    """With the schedule's sub-edge flow, ψ comes from one solve of the snapped interior
    curvature plus the boundary's (no separate snapped potentials): every route gives the
    same optimum, and ψ still has the snapped interior curvature and the loop sums."""
    from polarinterp.plugins.splatter import splat

    c = case(name)
    m, p0, p1, N = c.mesh, c.p0, c.p1, c.f0.N
    sp = splat(m, c.problem.sources, c.problem.targets, c.matching.plan, 6, sub_edge=True)
    assert sp.sub_edge is not None and sp.sub_edge[1:-1].nnz > 0
    plain = splat(m, c.problem.sources, c.problem.targets, c.matching.plan, 6)
    np.testing.assert_array_equal(sp.vertex_indices, plain.vertex_indices)
    schur = potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact", gram="schur")
    dense = potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact", gram="dense")
    cg = potentials(m, N, sp, p0.psi_v, p1.psi_v, "cg")
    snapped = potentials(m, N, plain, p0.psi_v, p1.psi_v, "exact", gram="schur")
    assert np.abs(schur.psi_v - dense.psi_v).max() < 1e-8
    assert np.abs(schur.psi_v - cg.psi_v).max() < 1e-6
    assert np.abs(schur.psi_v - snapped.psi_v).max() > 1e-6  # the flow moved the boundary
    inner = m.interior_vertices
    for r in (schur, dense, cg):
        assert r.residual < 1e-9
        lap = (m.laplacian @ r.psi_v.T).T
        np.testing.assert_allclose(
            lap[:, inner],
            TWO_PI * sp.vertex_indices[:, inner] / N - m.angle_defect[inner],
            atol=1e-9,
        )
        np.testing.assert_allclose(r.psi_v[1:-1].mean(axis=1), 0.0, atol=1e-12)


@pytest.mark.parametrize("sub_edge", [False, True])
def test_schur_route_forms_ginv_r_without_r(monkeypatch, sub_edge: bool) -> None:
    """``SchurGram.of_rhs`` (one bi-Laplacian solve per frame) is ``G⁻¹ R`` of the formed
    ``R`` (two Laplacian solves per frame, then ``G⁻¹``), and its ``X`` is at least as
    optimal: the projected gradient of eq. 6 at it is no larger."""
    from polarinterp.plugins import boundary_optimizer as bo
    from polarinterp.plugins.splatter import splat

    c = case("annulus")
    m, p0, p1, N = c.mesh, c.p0, c.p1, c.f0.N
    sp = splat(m, c.problem.sources, c.problem.targets, c.matching.plan, 6, sub_edge=sub_edge)
    seen = {}
    orig = bo._solve_exact

    def capture(*a):  # type: ignore[no-untyped-def]
        seen["a"] = a
        return orig(*a)

    monkeypatch.setattr(bo, "_solve_exact", capture)
    potentials(m, N, sp, p0.psi_v, p1.psi_v, "exact", gram="schur")
    M_apply, MT_apply, C, cc, rhs, n, _, mesh, bverts = seen["a"]
    sg = bo.SchurGram(M_apply, MT_apply, mesh, bverts)
    R = rhs.R()
    formed, direct = sg(R), sg.of_rhs(rhs)
    np.testing.assert_allclose(direct, formed, rtol=0, atol=1e-7 * np.abs(formed).max())
    k = np.arange(1, n)
    Q = np.sqrt(2.0 / n) * np.sin(np.pi * np.outer(k, k) / n)
    lam = 4.0 * np.sin(np.pi * k / (2.0 * n)) ** 2
    Lt = 2.0 * np.eye(n - 1) - np.eye(n - 1, k=1) - np.eye(n - 1, k=-1)

    def optimality(GinvR: np.ndarray) -> float:
        Gh = (GinvR @ Q) / lam
        GC = sg(C.T.copy())
        X = (Gh - GC @ np.linalg.solve(C @ GC, C @ Gh - cc @ Q)) @ Q
        np.testing.assert_allclose(C @ X, cc, atol=1e-12)
        g = MT_apply(M_apply(X @ Lt)) - R
        g -= C.T @ np.linalg.solve(C @ C.T, C @ g)
        return float(np.abs(g).max() / np.abs(R).max())

    assert optimality(direct) <= max(2.0 * optimality(formed), 1e-12)
