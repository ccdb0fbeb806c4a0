"""The legalisation QP by active set (polarinterp.numerics.active_set) against Clarabel,
its use in legalize_detail (warm starts, fallback, report counts, rotations handed on),
and the crossing solves the detail offsets reuse (polarinterp.numerics.subedge)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from polarinterp.field import decompose
from polarinterp.field.design import design_smoothest
from polarinterp.numerics import active_set
from polarinterp.numerics import legalize as lg
from polarinterp.numerics.active_set import ActiveSet, solve_active_set
from polarinterp.numerics.connection import smooth_connection
from polarinterp.numerics.patch_qp import patch_rows, patch_system
from tests.meshes import generated

N = 4
LIM = np.pi / N


def _spiky(spec: str, seed: int, amp: float = 1.6, spikes: int = 3):
    """A 4-RoSy connection on ``spec`` with ``spikes`` faces rotated by ``amp · π/N``."""
    m = generated(spec)
    p = decompose(m, design_smoothest(m, N, seed=0))
    g = smooth_connection(m, p.psi_v, p.alpha)
    rng = np.random.default_rng(seed)
    spike = np.zeros(m.n_faces)
    spike[rng.choice(m.n_faces, spikes, replace=False)] = amp * LIM
    if m.generators.shape[0]:  # and a face on a generator cycle
        spike[int(m.topology.edge_faces[int(m.generators[0].indices[0]), 0])] = amp * LIM
    theta = g + m.d1.T @ (p.psi_f + spike)
    theta[~m.interior_edges] = 0.0
    return m, p, g, spike, theta


def _patch(m, theta, bound, rings=3):
    """The legalisation's patch QP around the edges over ``bound``: both forms."""
    st = lg._structure(m)
    bnd = np.full(m.n_edges, bound)
    bad = np.flatnonzero(st.inner & (np.abs(theta) > bnd))
    assert bad.size
    from polarinterp.numerics.patch_qp import grow, rows_coo

    mark = grow(st.adj, np.unique(m.topology.edges[bad].reshape(-1)), rings)
    P = np.unique(rows_coo(st.vf, mark)[1])
    C = np.unique(st.fe[P].reshape(-1))
    C = C[st.inner[C]]
    rows = patch_rows(st.d1T, C, P)
    A, b, n_eq, n_in = patch_system(st.d1T, st.G, theta, bnd, C, P, rows)
    m_ = C.size
    Acsr = sp.csr_matrix(A)
    D = Acsr[n_eq : n_eq + m_]
    D.sort_indices()
    E = Acsr[:n_eq].tocoo() if n_eq else None
    return st.areas[P], D, -b[n_eq + m_ :], b[n_eq : n_eq + m_], E, (A, b, n_eq, n_in)


@pytest.mark.parametrize(("spec", "seed"), [("icosphere:3", 0), ("torus", 1), ("genus2", 2),
                                            ("annulus", 3)])  # fmt: skip
def test_active_set_is_the_qp_optimum(spec: str, seed: int) -> None:
    """The same optimum as Clarabel's (to its tolerance), the KKT conditions hold, and
    the objective is not above Clarabel's."""
    m, _, _, _, theta = _spiky(spec, seed)
    w, D, lo, hi, E, (A, b, n_eq, n_in) = _patch(m, theta, 0.9 * LIM)
    got = solve_active_set(w, D, lo, hi, E)
    assert got is not None
    x, act = got
    ref = lg._qp(w, A, b, n_eq, n_in)
    assert ref is not None
    np.testing.assert_allclose(x, ref, atol=1e-6)
    obj, obj_ref = 0.5 * float(w @ x**2), 0.5 * float(w @ ref**2)
    assert obj <= obj_ref * (1 + 1e-9) and obj == pytest.approx(obj_ref, rel=1e-6)
    Dx = D @ x
    assert np.all(Dx <= hi + 1e-10) and np.all(Dx >= lo - 1e-10)  # primal feasible
    if E is not None:
        assert np.abs(E @ x).max() <= 1e-10  # generator holonomies held
    at = np.where(act.sign > 0, hi[act.rows], lo[act.rows])
    np.testing.assert_allclose(Dx[act.rows], at, atol=1e-10)  # the active rows at a bound
    assert act.rows.size and act.iterations >= 1
    # nothing violated: x = 0
    zero = solve_active_set(w, D, np.minimum(lo, -1.0) - 10, np.maximum(hi, 1.0) + 10, E)
    assert zero is not None and not zero[0].any()


def test_equality_rows_are_held() -> None:
    """Equality rows (the generator constraints ``G d1ᵀβ = 0``; on the meshes' patches
    they cancel exactly, a closed dual cycle telescopes): a synthetic case against
    Clarabel."""
    rng = np.random.default_rng(3)
    p, m_ = 80, 60
    i = rng.integers(0, p, (m_, 2))
    i = i[i[:, 0] != i[:, 1]]
    D = sp.csr_matrix((np.tile([1.0, -1.0], i.shape[0]), (np.repeat(np.arange(i.shape[0]), 2),
                       i.ravel())), shape=(i.shape[0], p))  # fmt: skip
    D.sort_indices()
    t = rng.normal(0.0, 1.0, i.shape[0])
    lo, hi = t - 1.2, t + 1.2  # a quarter of the rows violated at x = 0
    E = sp.coo_matrix(rng.normal(0.0, 1.0, (2, p)) * (rng.random((2, p)) < 0.3))
    w = rng.uniform(0.5, 2.0, p)
    x, _ = solve_active_set(w, D, lo, hi, E)
    A = sp.vstack([E, D, -D]).tocsc()
    A.sort_indices()
    ref = lg._qp(w, A, np.concatenate([np.zeros(2), hi, -lo]), 2, 2 * D.shape[0])
    assert ref is not None
    np.testing.assert_allclose(x, ref, atol=1e-6)
    assert np.abs(E @ x).max() <= 1e-10
    assert 0.5 * float(w @ x**2) <= 0.5 * float(w @ ref**2) * (1 + 1e-9)


def test_any_hint_gives_the_same_optimum() -> None:
    m, _, _, _, theta = _spiky("torus", 7, spikes=5)
    w, D, lo, hi, E, _ = _patch(m, theta, 0.9 * LIM)
    x, act = solve_active_set(w, D, lo, hi, E)
    rng = np.random.default_rng(0)
    wrong = rng.choice(D.shape[0], 20, replace=False)
    for hint in (act, ActiveSet(wrong, rng.choice(np.array([-1, 1], dtype=np.int8), 20))):
        y, _ = solve_active_set(w, D, lo, hi, E, hint)
        np.testing.assert_allclose(y, x, atol=1e-12)
    # the optimum's own active set settles at once
    assert solve_active_set(w, D, lo, hi, E, act)[1].iterations == 1


def test_dependent_rows_whose_targets_agree_are_solved() -> None:
    """A cycle ``x0−x1, x1−x2, x2−x0`` (rows summing to zero, as an interior vertex's
    edges do) all held at their bounds, the targets adding up: solved on two of the
    rows, the third met with multiplier 0."""
    D = sp.csr_matrix(np.array([[1.0, -1.0, 0.0], [0.0, 1.0, -1.0], [-1.0, 0.0, 1.0]]))
    D.sort_indices()
    lo, hi = np.array([-1.0, -1.0, 1.0]), np.array([-0.5, -0.5, 2.0])  # x = 0 violates all
    x, act = solve_active_set(np.ones(3), D, lo, hi)
    np.testing.assert_allclose(x, [-0.5, 0.0, 0.5], atol=1e-15)
    assert act.rows.tolist() == [0, 1, 2] and act.iterations == 1


def test_dependent_rows_that_contradict_never_give_a_wrong_point() -> None:
    """Two copies of one violated row with different bounds: the rows contradict, so
    the one left out leaves the active set; the answer is the optimum or ``None``
    (the caller's interior point), never another point."""
    D = sp.csr_matrix(np.array([[1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, -1.0]]))
    for hi in (np.array([-0.5, -0.6, 1.0]), np.array([-0.6, -0.5, 1.0])):
        lo = np.array([-1.0, -1.0, -1.0])
        got = solve_active_set(np.ones(3), D, lo, hi)
        if got is not None:
            np.testing.assert_allclose(got[0], [-0.3, 0.3, 0.0], atol=1e-15)
    # without the duplicate: solved, x = the least-norm point on the bound
    x, _ = solve_active_set(np.ones(3), D[[1, 2]], lo[[1, 2]], hi[[0, 2]])
    np.testing.assert_allclose(x, [-0.3, 0.3, 0.0], atol=1e-15)


def _random_qp(seed: int):
    """A random QP of the patch form: rows ``x_i − x_j`` within ``t ± b``."""
    rng = np.random.default_rng(seed)
    p = int(rng.integers(10, 40))
    m_ = int(rng.integers(5, p))
    i = rng.integers(0, p, (m_, 2))
    i = i[i[:, 0] != i[:, 1]]
    D = sp.csr_matrix((np.tile([1.0, -1.0], i.shape[0]), (np.repeat(np.arange(i.shape[0]), 2),
                       i.ravel())), shape=(i.shape[0], p))  # fmt: skip
    D.sum_duplicates()
    D.sort_indices()
    t, b = rng.normal(0.0, 1.5, i.shape[0]), rng.uniform(0.5, 1.5, i.shape[0])
    return rng, rng.uniform(0.1, 3.0, p), D, t - b, t + b


def _clarabel(w, D, lo, hi):
    A = sp.vstack([D, -D]).tocsc()
    A.sort_indices()
    return lg._qp(w, A, np.concatenate([hi, -lo]), 0, 2 * D.shape[0])


def test_an_empty_active_set_is_checked_like_any_other() -> None:
    """A hint whose rows all leave (wrong-sign multipliers) empties the active set after
    the first update; ``x = 0`` then violates bounds and must not be returned."""
    rng, w, D, lo, hi = _random_qp(366)
    hint = ActiveSet(np.arange(D.shape[0]), rng.choice(np.array([-1, 1], dtype=np.int8),
                                                       D.shape[0]))  # fmt: skip
    ref = _clarabel(w, D, lo, hi)
    assert ref is not None
    for h in (None, hint):
        x, act = solve_active_set(w, D, lo, hi, None, h)
        Dx = D @ x
        assert np.all(Dx <= hi + 1e-10) and np.all(Dx >= lo - 1e-10)
        np.testing.assert_allclose(x, ref, atol=1e-6)
    assert act.iterations > 1  # the hinted solve went through an update


@pytest.mark.parametrize("seed", [1, 6, 10, 13, 14, 16])
def test_the_optimum_does_not_depend_on_the_scale_of_the_weights(seed: int) -> None:
    """Face areas in m² instead of mm² (w × 1e-6, 1e-12): the multipliers scale with w,
    the optimum does not."""
    _, w, D, lo, hi = _random_qp(seed)
    ref = _clarabel(w, D, lo, hi)
    assert ref is not None
    xs = []
    for scale in (1.0, 1e-6, 1e-12):
        got = solve_active_set(w * scale, D, lo, hi)
        assert got is not None
        xs.append(got[0])
    for x in xs:
        np.testing.assert_allclose(x, xs[0], atol=1e-9)
        np.testing.assert_allclose(x, ref, atol=1e-6)


def test_contradicting_dependent_rows_leave_and_the_optimum_is_reached(monkeypatch) -> None:
    """Random QPs whose active sets come to hold a cycle with contradicting targets: the
    rows left out leave, and what is returned is the QP's optimum (KKT verified, the
    objective not above Clarabel's, the point Clarabel's to its tolerance)."""
    raised: list[int] = []
    solve = active_set._solve_equality

    def spy(*args):
        try:
            return solve(*args)
        except active_set._DependentRowsError as dep:
            raised.append(dep.left.size)
            raise

    monkeypatch.setattr(active_set, "_solve_equality", spy)
    for seed in (219, 224, 292, 313):
        raised.clear()
        _, w, D, lo, hi = _random_qp(seed)
        got = solve_active_set(w, D, lo, hi)
        assert raised, seed  # the path under test was taken
        assert got is not None, seed
        x, act = got
        ref = _clarabel(w, D, lo, hi)
        assert ref is not None
        Dx = D @ x
        assert np.all(Dx <= hi + 1e-10) and np.all(Dx >= lo - 1e-10)
        at = np.where(act.sign > 0, hi[act.rows], lo[act.rows])
        np.testing.assert_allclose(Dx[act.rows], at, atol=1e-10)
        assert 0.5 * float(w @ x**2) <= 0.5 * float(w @ ref**2) * (1 + 1e-9)
        np.testing.assert_allclose(x, ref, atol=1e-5)


def _frames(spec: str = "torus"):
    """A 5-frame sequence whose middle frames need corrections."""
    m, p, g, spike, _ = _spiky(spec, 3, amp=1.5, spikes=4)
    ts = np.array([0.0, 0.6, 0.8, 1.0, 0.0])
    psi = p.psi_f[None] + ts[:, None] * spike[None]
    return m, np.stack([g] * 5), psi


def test_legalize_detail_counts_its_qps_and_hands_on_the_rotations() -> None:
    m, G, psi = _frames()
    res = lg.legalize_detail(m, N, G, psi)
    assert res.corrected and not res.failed
    qp = res.to_dict()["qp_solves"]
    assert qp == {"active_set": len(res.corrected), "interior_point": 0, "infeasible": 0}
    th = lg.interior_rotation(m, G, res.psi_f)
    np.testing.assert_allclose(res.theta_in, th, atol=1e-12)
    # a warm start carried from the previous sequence: the same corrections
    warm = lg.WarmStart()
    lg.legalize_detail(m, N, G, psi, warm=warm)
    assert warm.edges.size and warm.active_set == len(res.corrected)
    again = lg.legalize_detail(m, N, G, psi, warm=warm)
    np.testing.assert_allclose(again.psi_f, res.psi_f, atol=1e-12)
    assert warm.active_set == 2 * len(res.corrected)


def test_unsettled_active_set_falls_back_to_clarabel(monkeypatch) -> None:
    m, G, psi = _frames()
    ref = lg.legalize_detail(m, N, G, psi)
    monkeypatch.setattr(lg, "solve_active_set", lambda *a, **k: None)
    res = lg.legalize_detail(m, N, G, psi)
    assert res.corrected == ref.corrected
    assert res.to_dict()["qp_solves"] == {
        "active_set": 0, "interior_point": len(res.corrected), "infeasible": 0
    }
    np.testing.assert_allclose(res.psi_f, ref.psi_f, atol=1e-6)  # Clarabel's tolerance
    assert res.max_excess_after <= 0.95 + 1e-6


def test_a_rejected_active_set_point_falls_back_to_clarabel(monkeypatch) -> None:
    """An active-set point that fails the bounds check is not the end of the patch:
    Clarabel solves the same patch, and the count says so."""
    m, G, psi = _frames()
    ref = lg.legalize_detail(m, N, G, psi)
    empty = ActiveSet(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int8))
    monkeypatch.setattr(lg, "solve_active_set", lambda w, *a, **k: (np.zeros(w.size), empty))
    res = lg.legalize_detail(m, N, G, psi)
    assert res.corrected == ref.corrected and not res.failed
    assert res.to_dict()["qp_solves"] == {
        "active_set": 0, "interior_point": len(res.corrected), "infeasible": 0
    }
    np.testing.assert_allclose(res.psi_f, ref.psi_f, atol=1e-6)


def test_qp_solves_count_outcomes_not_attempts(monkeypatch) -> None:
    """Patches that neither solver solves are counted as infeasible (one per ring tried),
    not as interior-point solves."""
    m, G, psi = _frames()
    monkeypatch.setattr(lg, "solve_active_set", lambda *a, **k: None)
    monkeypatch.setattr(lg, "_qp", lambda *a, **k: None)
    rings = (2, 4)
    res = lg.legalize_detail(m, N, G, psi, rings=rings)
    assert res.failed and not res.corrected
    assert res.to_dict()["qp_solves"] == {
        "active_set": 0, "interior_point": 0, "infeasible": len(rings) * len(res.failed)
    }


def test_interior_rotation_is_the_full_product_on_interior_edges() -> None:
    m, G, psi = _frames("annulus")
    full = G + (m.d1.T @ psi.T).T
    np.testing.assert_array_equal(lg.interior_rotation(m, G, psi), full[:, m.interior_edges])
    np.testing.assert_array_equal(
        lg.interior_excess(m, N, G, psi), lg.rotation_excess(m, N, full)
    )


def test_detail_offsets_from_kept_crossing_solves_equal_the_solve() -> None:
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics import subedge as se

    def fresh():
        return TriMesh.builtin("torus")

    rng = np.random.default_rng(1)
    m = fresh()
    edges = rng.choice(np.flatnonzero(m.interior_edges), 12, replace=False)
    frames = rng.choice(np.array([0, 1, 2, 4, 5]), 30)  # frame 3 without flow
    W = sp.csr_matrix(
        (rng.uniform(-0.5, 0.5, 30), (frames, rng.choice(edges, 30))), shape=(6, m.n_edges)
    )
    solved = se.detail_offsets(m, N, W)  # nothing kept yet: solved
    assert se.crossing_solves(m).edges.size == 0
    rot = se.crossing_rotation(m, edges)
    np.testing.assert_array_equal(se.crossing_solves(m).edges, np.sort(edges))
    assert se.crossing_solves(m).rows.shape == (edges.size, m.n_face_groups)

    def no_solve(*a, **k):
        raise AssertionError("solved although every column is kept")

    fac = m.face_laplacian_factor
    orig = fac.solve
    fac.solve = no_solve
    try:
        kept = se.detail_offsets(m, N, W)
        np.testing.assert_array_equal(se.crossing_rotation(m, edges[::-1]), rot[::-1])
    finally:
        fac.solve = orig
    np.testing.assert_allclose(kept, solved, atol=1e-12)
    assert not kept[3].any()
    # an edge not kept: solved again (and the same as on a fresh mesh)
    other = int(np.setdiff1d(np.flatnonzero(m.interior_edges), edges)[0])
    W2 = sp.csr_matrix(([0.25], ([0], [other])), shape=(1, m.n_edges))
    np.testing.assert_allclose(se.detail_offsets(m, N, W2), se.detail_offsets(fresh(), N, W2),
                               atol=1e-12)  # fmt: skip


def test_a_run_releases_the_kept_crossing_solves() -> None:
    """The splatter's pace keeps its solves for the offsets; eq. 8 drops them when done."""
    from polarinterp.field.design import design_from_indices
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics import subedge as se
    from polarinterp.run import interpolate

    m = TriMesh.builtin("torus")
    inner = np.flatnonzero(m.interior_vertices)
    f0 = design_from_indices(m, 1, {int(inner[0]): 1, int(inner[200]): -1}).field
    f1 = design_from_indices(m, 1, {int(inner[40]): 1, int(inner[200]): -1}).field
    seen = []
    orig = se.detail_offsets

    def spy(mesh, N, flow):
        seen.append(se.crossing_solves(mesh).edges.size)
        return orig(mesh, N, flow)

    se.detail_offsets = spy
    try:
        res = interpolate(m, f0, f1, 10)
    finally:
        se.detail_offsets = orig
    assert res.segments[0].statuses["splatter"]["pace"] == "field"
    assert seen and seen[0] > 0  # the offsets found the pace's columns
    assert se.crossing_solves(m).edges.size == 0  # and they were released after eq. 8


def test_an_iterative_face_factor_keeps_no_columns_and_solves_the_offsets() -> None:
    """With ``cg`` the pace's unrefined columns are 1e-8 from the checked solve: not kept,
    and kept columns (were there any) not used."""
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics import subedge as se

    t = TriMesh.builtin("torus")
    m = TriMesh(t.V, t.F, poisson="cg")
    assert not m.face_laplacian_factor.direct
    assert TriMesh.builtin("torus").face_laplacian_factor.direct  # the default's
    rng = np.random.default_rng(1)
    edges = np.sort(rng.choice(np.flatnonzero(m.interior_edges), 12, replace=False))
    W = sp.csr_matrix((rng.uniform(-0.5, 0.5, 12), (np.arange(12) % 3, edges)),
                      shape=(3, m.n_edges))  # fmt: skip
    se.crossing_rotation(m, edges)
    assert se.crossing_solves(m).edges.size == 0
    ref = se.detail_offsets(m, N, W)
    se.crossing_solves(m).keep(edges, np.zeros((edges.size, m.n_face_groups)))  # wrong rows
    np.testing.assert_array_equal(se.detail_offsets(m, N, W), ref)
    assert np.abs(ref).max() > 0.1


@pytest.mark.parametrize("spec", ["torus", "annulus"])
def test_detail_offsets_equal_the_earlier_expression(spec: str) -> None:
    """The offsets scaled and centred in place on the solution viewed transposed
    (:func:`_centred_rows`: no gather on a closed mesh, consecutive frames written as a
    slice) are the earlier ``full = −(2π/N)·βᵀ[:, face_group]; out[rows] = full −
    mean(full)`` bit for bit, on a closed mesh and one with boundary loops, frames with
    flow consecutive or not, solved or from kept columns."""
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics import subedge as se

    m = TriMesh.builtin(spec)
    assert (m.n_face_groups == m.n_faces) == (spec == "torus")
    rng = np.random.default_rng(3)
    edges = rng.choice(np.flatnonzero(m.interior_edges), 8, replace=False)
    for frames in (np.array([1, 2, 3, 4]), np.array([1, 3, 4, 6])):
        idx = rng.choice(frames, 20)
        W = sp.csr_matrix((rng.uniform(-0.5, 0.5, 20), (idx, rng.choice(edges, 20))),
                          shape=(8, m.n_edges))  # fmt: skip
        got = se.detail_offsets(m, N, W)
        rows = np.flatnonzero(np.diff(W.indptr))
        beta = m.face_laplacian_factor.solve(np.asarray((m.d1_reduced @ W[rows].T).todense()))
        full = -(2 * np.pi / N) * np.ascontiguousarray(beta.T)[:, m.face_group]
        want = np.zeros_like(got)
        want[rows] = full - full.mean(axis=1, keepdims=True)
        np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))
        assert not got[np.setdiff1d(np.arange(8), rows)].any()
        np.testing.assert_allclose(got.mean(axis=1), 0.0, atol=1e-15)
        se.crossing_rotation(m, edges)  # kept: the sparse combination of their rows
        C = sp.csr_matrix(W[rows])
        C.sort_indices()
        col = se.crossing_solves(m).find(C.indices)
        full = -(2 * np.pi / N) * np.asarray(
            sp.csr_matrix((C.data, col, C.indptr), shape=(rows.size, edges.size))
            @ se.crossing_solves(m).rows)[:, m.face_group]  # fmt: skip
        want[rows] = full - full.mean(axis=1, keepdims=True)
        kept = se.detail_offsets(m, N, W)
        np.testing.assert_array_equal(kept.view(np.uint64), want.view(np.uint64))
        se.release_crossing_solves(m)
