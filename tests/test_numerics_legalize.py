"""Legal connections (polarinterp.numerics.legalize): |θ_e| < π/N after the detail stage."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from polarinterp.errors import InputError
from polarinterp.field import decompose
from polarinterp.field.design import design_from_indices, design_smoothest
from polarinterp.field.matching import connection_indices
from polarinterp.mesh.geometry import wrap_angle
from polarinterp.numerics.connection import smooth_connection
from polarinterp.numerics.legalize import legalize_detail, rotation_excess
from polarinterp.run.metrics import evaluate, mismatch_warning
from polarinterp.run.report import run_warnings
from tests.meshes import generated
from tests.pipeline_helpers import interp, no_spread

N = 4
LIM = np.pi / N


def _key(spec: str):
    """The polar parts of the smoothest 4-RoSy on ``spec`` (a keyframe)."""
    m = generated(spec)
    f = design_smoothest(m, N, seed=0)
    p = decompose(m, f)
    g = smooth_connection(m, p.psi_v, p.alpha)
    return m, p, g


def _theta(m, g, psi_f):
    th = g + m.d1.T @ psi_f
    th[~m.interior_edges] = 0.0
    return th


def _indices(m, th):
    w = wrap_angle(th, 2 * np.pi / N)
    w[~m.interior_edges] = 0.0
    return connection_indices(m, w, N)


def _spike_face(m, spec):
    """A face where a local rotation also tests the loop / generator invariance."""
    t = m.topology
    if m.n_boundary_loops:  # a face with a boundary edge (its loop's index must not move)
        e = int(np.flatnonzero(~t.interior)[0])
        return int(max(t.edge_faces[e]))
    if m.generators.shape[0]:  # a face on a generator cycle
        e = int(m.generators[0].indices[0])
        return int(t.edge_faces[e, 0])
    return m.n_faces // 2


@pytest.mark.parametrize("spec", ["icosphere:3", "annulus", "torus", "genus2"])
def test_legalize_repairs_a_spike_and_keeps_every_index(spec):
    m, p, g = _key(spec)
    f0 = _spike_face(m, spec)
    spike = np.zeros(m.n_faces)
    spike[f0] = 1.6 * LIM  # rotates one face: its interior edges exceed π/N
    psi = np.stack([p.psi_f, p.psi_f + spike, p.psi_f])
    G = np.stack([g, g, g])
    before = _theta(m, g, psi[1])
    assert rotation_excess(m, N, before[None])[0] > 1.0
    key = _indices(m, _theta(m, g, p.psi_f))
    res = legalize_detail(m, N, G, psi, margin=0.05)
    assert res.corrected == [1] and res.failed == []
    np.testing.assert_array_equal(res.psi_f[0], psi[0])  # keyframes untouched
    np.testing.assert_array_equal(res.psi_f[2], psi[2])
    after = _theta(m, g, res.psi_f[1])
    assert np.abs(after[m.interior_edges]).max() <= 0.95 * LIM + 1e-7
    assert res.max_excess_after <= 0.95 + 1e-7 and res.max_excess_before > 1.0
    got = _indices(m, after)
    np.testing.assert_array_equal(got.vertex, key.vertex)
    np.testing.assert_array_equal(got.boundary, key.boundary)
    np.testing.assert_array_equal(got.generator, key.generator)
    # generator holonomies are held exactly (not just modulo 2π/N)
    np.testing.assert_allclose(m.generators @ after, m.generators @ before, atol=1e-9)
    # the correction is local: faces far from the spike keep their detail
    changed = np.flatnonzero(np.abs(res.psi_f[1] - psi[1]) > 1e-12)
    assert 0 < changed.size < m.n_faces // 4


def test_legal_frames_are_left_alone():
    m, p, g = _key("annulus")
    psi = np.stack([p.psi_f] * 3)
    res = legalize_detail(m, N, np.stack([g] * 3), psi)
    assert res.corrected == [] and res.failed == []
    np.testing.assert_array_equal(res.psi_f, psi)
    assert res.max_excess_after == res.max_excess_before < 1.0


def test_correction_is_continuous_in_the_data():
    m, p, g = _key("icosphere:3")
    f0 = m.n_faces // 2
    amps = np.linspace(1.2, 1.3, 6) * LIM
    betas = []
    for a in amps:
        spike = np.zeros(m.n_faces)
        spike[f0] = a
        psi = np.stack([p.psi_f, p.psi_f + spike, p.psi_f])
        res = legalize_detail(m, N, np.stack([g] * 3), psi)
        betas.append(res.psi_f[1] - psi[1])
    steps = [np.abs(b1 - b0).max() for b0, b1 in itertools.pairwise(betas)]
    assert max(steps) <= 2.0 * (amps[1] - amps[0])  # Lipschitz, no jumps between patches


def test_infeasible_bound_is_reported_not_hidden():
    m = generated("torus")
    inner = np.flatnonzero(m.interior_vertices)
    key = decompose(m, design_from_indices(m, N, {}).field)
    mid = decompose(m, design_from_indices(m, N, {int(inner[0]): 1, int(inner[-1]): -1}).field)
    g = np.stack([smooth_connection(m, q.psi_v, q.alpha) for q in (key, mid, key)])
    psi = np.stack([key.psi_f, mid.psi_f, key.psi_f])
    # (1 − 0.99) π/N per edge cannot carry a ±1/4 singularity's 2π/N around its vertex
    res = legalize_detail(m, N, g, psi, margin=0.99, rings=(1, 2))
    assert res.failed == [1] and res.corrected == []
    np.testing.assert_array_equal(res.psi_f, psi)
    assert res.max_excess_after == res.max_excess_before


def test_margin_is_checked():
    m, p, g = _key("icosphere:3")
    with pytest.raises(InputError, match="margin"):
        legalize_detail(m, N, g[None], p.psi_f[None], margin=1.0)


# A coarse sphere with twelve +1/6 singularities moving to twelve others, paths snapped
# without spreading: one frame puts more than π/6 on an edge (found by a seeded search).
S0 = (56, 60, 107, 42, 102, 65, 154, 142, 120, 67, 157, 97)
S1 = (100, 75, 88, 136, 115, 147, 122, 50, 19, 12, 130, 76)


@pytest.fixture(scope="module")
def crowded_sphere():
    m = generated("icosphere:2")
    f0 = design_from_indices(m, 6, dict.fromkeys(S0, 1)).field
    f1 = design_from_indices(m, 6, dict.fromkeys(S1, 1)).field
    return m, f0, f1


def _run(m, f0, f1, *, legalize: bool = True, detail: str = "closed"):
    """Ten frames with plain snapping, detail interpolator ``detail`` (legalising or not)."""
    stages = no_spread(detail_interpolator={"name": detail, "options": {"legalize": legalize}})
    it = interp(m, f0, f1, 10, stages=stages)
    return it, evaluate(it)


def test_pipeline_without_legalization_shows_the_failure(crowded_sphere):
    m, f0, f1 = crowded_sphere
    it, ev = _run(m, f0, f1, legalize=False)
    assert ev["mismatched_frames"]  # what the paper's pipeline gives here
    # and the run says so, with the option that keeps them (report.json, the CLI)
    it.metrics = ev
    said = [w for w in run_warnings(it) if "show other singularities than prescribed" in w]
    assert len(said) == 1 and "legalize: true" in said[0]
    assert said[0].startswith(f"{len(ev['mismatched_frames'])} of 11 frames (")


def test_mismatch_warning_names_the_frames() -> None:
    frames = [{}] * 20
    assert mismatch_warning({"mismatched_frames": [], "frames": frames}) is None
    w = mismatch_warning({"mismatched_frames": [2, 3, 4, 9, 11, 12], "frames": frames})
    assert w is not None and w.startswith("6 of 20 frames (2-4, 9, 11-12) show other")
    assert "legalize" not in w  # the option's value unknown: no hint
    many = mismatch_warning({"mismatched_frames": list(range(1, 20, 2))}, legalize=True)
    assert many is not None and many.startswith("10 frames (1, 3, 5, 7, 9, 11, …) show")


@pytest.mark.parametrize("detail", ["closed", "cg"])
def test_pipeline_with_legalization_matches_every_frame(crowded_sphere, detail):
    m, f0, f1 = crowded_sphere
    _, bad = _run(m, f0, f1, legalize=False, detail=detail)
    it, ev = _run(m, f0, f1, legalize=True, detail=detail)
    assert ev["singularities_match"] and ev["index_theorem"]
    assert ev["keyframe_error"] < 1e-6
    legal = it.segments[0].statuses["detail_interpolator"]["legalization"]
    assert set(bad["mismatched_frames"]) <= set(legal["corrected_frames"])
    assert legal["failed_frames"] == [] and legal["max_rotation_after"] < 1.0
    # a local fix: temporal smoothness stays what it was
    assert ev["mean_angle_change"] == pytest.approx(bad["mean_angle_change"], rel=0.05)


def test_detail_methods_agree_with_legalization(crowded_sphere):
    m, f0, f1 = crowded_sphere
    a, _ = _run(m, f0, f1, detail="closed")
    b, _ = _run(m, f0, f1, detail="cg")
    d = np.angle(np.exp(1j * 6 * (a.angles - b.angles))) / 6
    assert np.abs(d).max() < 1e-7


def test_detail_objective_is_that_of_the_returned_detail(crowded_sphere):
    """The stage's objective is eq. 8 at the legalised ψ_f (≥ the unconstrained optimum)."""
    m, f0, f1 = crowded_sphere
    it, _ = _run(m, f0, f1)
    st = it.segments[0].statuses["detail_interpolator"]
    legal = st["legalization"]
    assert legal["corrected_frames"]
    g = smooth_connection(m, it.psi_v, it.alpha)
    th = g + (m.d1.T @ it.psi_f.T).T
    th[:, ~m.interior_edges] = 0.0
    obj = 0.5 * float((np.diff(th, axis=0) ** 2).sum())
    assert st["objective"] == pytest.approx(obj, rel=1e-9)
    assert obj >= legal["objective_before"] - 1e-12


def test_holonomy_beyond_the_edges_fails_without_a_qp(monkeypatch):
    """A vertex whose holonomy its edges cannot carry under the bound: no patch can help
    (d1ᵀβ keeps every vertex holonomy), so no QP is solved."""
    import polarinterp.numerics.legalize as lg

    m = generated("torus")
    inner = np.flatnonzero(m.interior_vertices)
    mid = design_from_indices(m, N, {int(inner[0]): 1, int(inner[-1]): -1})

    def no_qp(*a, **k):
        raise AssertionError("QP solved although no patch can be feasible")

    monkeypatch.setattr(lg, "_patch_qp", no_qp)  # both solvers of the patch QP
    # (1 − 0.99) π/N per edge cannot carry a ±1/4 singularity's 2π/N around its vertex
    assert lg.legal_correction(m, mid.theta, 0.01 * LIM, whole_mesh=True) is None
    # a feasible bound still reaches the QP
    with pytest.raises(AssertionError, match="QP solved"):
        lg.legal_correction(m, mid.theta, 0.9 * np.abs(mid.theta).max(), whole_mesh=True)


def _old_loop(m, n_, g, psi, margin=0.05, rings=(2, 4, 8, 16)):
    """The earlier per-frame loop of ``legalize_detail``, verbatim: the whole-mesh
    correction ``β`` added to every face and ``d1ᵀβ`` to every edge."""
    import polarinterp.numerics.legalize as lg

    st = lg._structure(m)
    ii = st.inner_idx
    theta_in = lg.interior_rotation(m, g, psi)
    lim = np.pi / n_
    bound = np.full(m.n_edges, (1.0 - margin) * lim)
    for k in (0, g.shape[0] - 1):
        bound[ii] = np.maximum(bound[ii], np.minimum(np.abs(theta_in[k]), lim * (1.0 - 1e-9)))
    caps, warm, psi = st.caps(bound), lg.WarmStart(), psi.copy()
    corrected, failed = [], []
    for k in range(1, g.shape[0] - 1):
        if not (np.abs(theta_in[k]) > bound[ii]).any():
            continue
        th = np.zeros(m.n_edges)
        th[ii] = theta_in[k]
        beta = lg._legal_correction(m, th, bound, rings, caps=caps, warm=warm)
        if beta is None:
            failed.append(k)
            continue
        psi[k] += beta
        theta_in[k] += st.d1T_in @ beta
        corrected.append(k)
    return psi, theta_in, corrected, failed


@pytest.mark.parametrize("spec", ["icosphere:2", "annulus:8"])
def test_patch_local_updates_equal_the_whole_mesh_ones(spec):
    """The corrected frames' detail and rotations updated on the patch only (the faces
    and edges the QP changed) equal the earlier whole-mesh additions, value for value;
    a frame no patch can fix is reported failed in both."""
    import polarinterp.numerics.legalize as lg

    m = generated(spec)
    rng = np.random.default_rng(5)
    n1 = 6
    g = np.zeros((n1, m.n_edges))
    inner = np.flatnonzero(m.interior_edges)
    for k in range(1, n1 - 1):  # spikes over the bound on a few edges per frame
        e = rng.choice(inner, 4, replace=False)
        g[k, e] = rng.uniform(0.96, 1.3, 4) * LIM * rng.choice([-1.0, 1.0], 4)
    g[3, inner[:8]] = 3.0  # a frame whose holonomies no bound carries: fails
    psi = rng.normal(0.0, 1e-3, (n1, m.n_faces))
    psi_old, th_old, corrected, failed = _old_loop(m, N, g, psi)
    got = lg.legalize_detail(m, N, g, psi)
    assert got.corrected == corrected and got.failed == failed
    assert corrected and failed
    np.testing.assert_array_equal(got.psi_f, psi_old)
    np.testing.assert_array_equal(got.theta_in, th_old)
    full = lg.legal_correction(m, np.where(m.interior_edges, g[1], 0.0), 0.95 * LIM)
    assert full is not None and full.shape == (m.n_faces,) and np.abs(full).max() > 0
