"""End-to-end interpolation through the Python API (:func:`polarinterp.run.interpolate`),
checked with the quality metrics (:func:`polarinterp.run.metrics.evaluate`).

Meshes are generated and fine enough that principal matching can recover every
prescribed index (the recomputed-singularities metric needs ``|θ_e| < π/N``).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from polarinterp.errors import InputError, TopologyError
from polarinterp.field import NRoSyField, decompose
from polarinterp.field.design import design_from_indices, design_smoothest
from polarinterp.mesh import TriMesh
from polarinterp.run import PAPER, Result, baseline_metrics, evaluate
from tests.pipeline_helpers import (
    TIMED_STAGES,
    design,
    interp,
    interp_keyframes,
    match,
    no_spread,
    segment_transfers,
)


def check(mesh: TriMesh, fields, res: Result, *, tol: float = 1e-6) -> dict:
    assert res.mesh is mesh and all(a is b for a, b in zip(res.keyframes, fields, strict=True))
    ev = evaluate(res)
    assert ev["singularities_match"], ev["mismatched_frames"]
    assert ev["index_theorem"]
    assert ev["keyframe_error"] < tol
    assert ev["reproduction_error"] < tol
    assert np.all(np.isfinite(res.angles))
    for kind in TIMED_STAGES:
        assert kind in res.stage_times
    assert all(s.statuses["matcher"]["integral"] for s in res.segments)
    return ev


CUBE = [np.array(p) / np.sqrt(3) for p in itertools.product([-1, 1], repeat=3)]
ROT = np.array([[np.cos(0.4), -np.sin(0.4), 0], [np.sin(0.4), np.cos(0.4), 0], [0, 0, 1]])


@pytest.fixture(scope="module")
def sphere():
    return TriMesh.builtin("icosphere:3")


def test_sphere_vector_field(sphere) -> None:
    f0 = design(sphere, 1, [((0, 0, 1), 1), ((0, 0, -1), 1)])
    f1 = design(sphere, 1, [((1, 0, 0), 1), ((-1, 0, 0), 1)])
    r = interp(sphere, f0, f1, 8)
    ev = check(sphere, [f0, f1], r)
    # singularities really move: the middle frame has them elsewhere
    mid = set(np.flatnonzero(r.vertex_indices[4]))
    assert mid.isdisjoint(np.flatnonzero(r.vertex_indices[0]))
    assert mid.isdisjoint(np.flatnonzero(r.vertex_indices[-1]))
    base = baseline_metrics(sphere, f0, f1, 8)
    assert len(base["n_singularities"]) == 9
    assert ev["mean_angle_change"] > 0
    assert np.all(r.magnitudes == 1.0)


def test_sphere_cross_field(sphere) -> None:
    f0 = design(sphere, 4, [(p, 1) for p in CUBE])
    f1 = design(sphere, 4, [(ROT @ p, 1) for p in CUBE])
    r = interp(sphere, f0, f1, 6)
    check(sphere, [f0, f1], r)
    assert r.N == 4 and r.vertex_indices.sum(axis=1).tolist() == [8] * 7


def test_sphere_cross_field_split(sphere) -> None:
    """An index-2/4 singularity splits into two +1/4 ones."""
    f0 = design(sphere, 4, [(p, 1) for p in CUBE[:6]] + [((0, 0, 1), 2)])
    f1 = design(sphere, 4, [(ROT @ p, 1) for p in CUBE])
    r = interp(sphere, f0, f1, 6)
    check(sphere, [f0, f1], r)


@pytest.fixture(scope="module")
def torus():
    return TriMesh.builtin("torus:48")


def test_torus_singularity_crosses_a_generator(torus) -> None:
    f0 = design(torus, 1, [((1.5, 0, 0.4), 1), ((1.5, 0, -0.4), -1)])
    f1 = design(torus, 1, [((-1.5, 0, 0.4), 1), ((-1.5, 0, -0.4), -1)])
    res = {}
    for gen in ("dp", "greedy", "fixed"):
        r = interp(torus, f0, f1, 10, stages={"generator_solver": gen})
        res[gen] = (r, check(torus, [f0, f1], r))
    r, ev = res["dp"]
    assert len({tuple(g) for g in r.generator_indices}) > 1  # Fig. 6/7: the index changes
    g = {k: v[0].segments[0].statuses["generator_solver"]["objective"] for k, v in res.items()}
    assert g["dp"] <= g["greedy"] + 1e-9 <= g["fixed"] + 1e-9
    # the integers follow the crossings: every solver finds the same continuous sequence
    for other in ("greedy", "fixed"):
        np.testing.assert_array_equal(res[other][0].generator_indices, r.generator_indices)
    assert ev["forced_generator_changes"] == [] and ev["spike_ratio"] <= 3.0


def test_torus_pair_creation_from_a_regular_field(torus) -> None:
    f0 = design(torus, 1, [])
    f1 = design(torus, 1, [((-1.5, 0, 0.4), 1), ((-1.5, 0, -0.4), -1)])
    r = interp(torus, f0, f1, 6)
    check(torus, [f0, f1], r)
    assert not r.vertex_indices[0].any() and np.count_nonzero(r.vertex_indices[3]) == 2


def test_genus2(torus) -> None:
    m = TriMesh.builtin("genus2:6")
    f0 = design(m, 1, [((0.5, 0, 0.2), -1), ((-0.5, 0, 0.2), -1)])
    f1 = design(m, 1, [((0.5, 0, -0.2), -1), ((-0.5, 0, -0.2), -1)])
    r = interp(m, f0, f1, 8)
    check(m, [f0, f1], r)
    assert r.generator_indices.shape == (9, 4)


@pytest.fixture(scope="module")
def annulus():
    m = TriMesh.builtin("annulus:12")
    f0 = design(m, 1, [((0.7, 0, 0), 1)], boundary={0: -1, 1: 0})
    f1 = design(m, 1, [((-0.7, 0, 0), 1)], boundary={0: 0, 1: -1})
    return m, f0, f1


def test_annulus_merge_into_boundary_and_split_off(annulus) -> None:
    m, f0, f1 = annulus
    r = interp(m, f0, f1, 10)
    check(m, [f0, f1], r)
    kinds = {(a[0], b[0]) for a, b, _ in segment_transfers(r)}
    assert ("vertex", "loop") in kinds and ("loop", "vertex") in kinds
    # loop budgets change in time: index flows through the boundary
    assert len({tuple(b) for b in r.boundary_indices}) > 1


def test_annulus_paper_choices_agree_with_exact_ones(annulus) -> None:
    m, f0, f1 = annulus
    # the same splatting (the paper snaps only); the solvers differ
    snap = {"splatter": {"name": "geodesic",
                         "options": {"spread": False, "sub_edge": False, "pace": "arc"}}}
    fast = interp(m, f0, f1, 6, stages=snap)
    paper = interp(m, f0, f1, 6, **PAPER)
    check(m, [f0, f1], paper)
    np.testing.assert_array_equal(fast.vertex_indices, paper.vertex_indices)
    np.testing.assert_array_equal(fast.boundary_indices, paper.boundary_indices)
    assert np.abs(fast.psi_v - paper.psi_v).max() < 1e-6
    assert np.abs(fast.psi_f - paper.psi_f).max() < 1e-6
    d = fast.field(3).angle_error(paper.field(3))
    assert d.max() < 1e-3  # the SDP relaxation is solved to ~1e-6 relative accuracy


def test_disk_cross_field_through_the_boundary() -> None:
    """Fig. 13: four +1/4 turn into four −1/4 by exchanging index with the boundary.

    With plain snapping (the paper, ``spread=False``) the two units of a ±2/4 transfer
    leave or reach the loop on one vertex, right next to the boundary, where principal
    matching cannot resolve them; only those vertices may disagree. Spreading overlapping
    units (the default) resolves every frame.
    """
    m = TriMesh.builtin("disk:12")
    pts = [(0.5 * np.cos(a), 0.5 * np.sin(a), 0) for a in np.arange(4) * np.pi / 2 + np.pi / 4]
    f0 = design(m, 4, [(p, 1) for p in pts])
    f1 = design(m, 4, [(p, -1) for p in pts])
    r = interp(m, f0, f1, 6)
    check(m, [f0, f1], r)
    assert r.boundary_indices[0, 0] == 0 and r.boundary_indices[-1, 0] == 8
    snap = interp(m, f0, f1, 6, stages=no_spread())
    ev = evaluate(snap)
    assert ev["index_theorem"] and ev["keyframe_error"] < 1e-6
    bnd = m.topology.boundary_vertex_mask
    near = np.zeros(m.n_vertices, bool)
    e = m.topology.edges
    near[e[bnd[e[:, 0]], 1]] = True
    near[e[bnd[e[:, 1]], 0]] = True
    for fr in ev["frames"]:
        assert all(near[v] for v in fr["extra_singular_vertices"])


def test_identical_keyframes_give_a_constant_sequence(sphere) -> None:
    f = design_smoothest(sphere, 4, seed=2)
    r = interp(sphere, f, f, 5)
    check(sphere, [f, f], r)
    for k in range(r.n_frames):
        assert f.angle_error(r.field(k)).max() < 1e-9


def test_single_step(annulus) -> None:
    m, f0, f1 = annulus
    r = interp(m, f0, f1, 1)
    check(m, [f0, f1], r)
    assert r.n_frames == 2 and r.times.tolist() == [0.0, 1.0]


def test_magnitudes_interpolate_in_log_space(sphere) -> None:
    f0 = design_smoothest(sphere, 1, seed=1)
    f1 = design_smoothest(sphere, 1, seed=2)
    f0 = NRoSyField(1, f0.angles, np.full(sphere.n_faces, 1.0))
    f1 = NRoSyField(1, f1.angles, np.full(sphere.n_faces, 4.0))
    r = interp(sphere, f0, f1, 2)
    np.testing.assert_allclose(r.magnitudes[1], 2.0)


def test_three_keyframes_piecewise(sphere) -> None:
    fs = [
        design(sphere, 1, [((0, 0, 1), 1), ((0, 0, -1), 1)]),
        design(sphere, 1, [((1, 0, 0), 1), ((-1, 0, 0), 1)]),
        design(sphere, 1, [((0, 1, 0), 1), ((0, -1, 0), 1)]),
    ]
    r = interp_keyframes(sphere, fs, [4, 2], times=[0.0, 1.0, 1.5])
    assert r.keyframe_frames == [0, 4, 6]
    np.testing.assert_allclose(r.times, [0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5])
    assert len(r.segments) == 2 and all("matcher" in s.stages for s in r.segments)
    check(sphere, fs, r)
    assert len(r.frames_dict()) == 7


def test_mismatched_N_is_a_clear_error(sphere) -> None:
    f1 = design_smoothest(sphere, 1, seed=1)
    f4 = design_smoothest(sphere, 4, seed=1)
    with pytest.raises(InputError, match="different symmetry orders"):
        interp(sphere, f1, f4, 4)


def test_field_of_another_mesh_is_a_clear_error(sphere) -> None:
    other = TriMesh.builtin("icosphere:2")
    with pytest.raises(InputError, match="faces but the mesh has"):
        interp(sphere, design_smoothest(other, 1), design_smoothest(sphere, 1), 4)


def test_bad_frame_counts(sphere) -> None:
    f = design_smoothest(sphere, 1)
    for bad in (0, -1, 2.5):
        with pytest.raises(InputError):
            interp(sphere, f, f, bad)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        interp_keyframes(sphere, [f, f, f], 2, times=[0, 2, 1])


def test_corrupted_indices_are_a_topology_error(sphere) -> None:
    f = design_smoothest(sphere, 1)
    idx = decompose(sphere, f).indices
    with pytest.raises(TopologyError):
        bad = type(idx)(1, idx.vertex * 2, idx.boundary, idx.generator, idx.chi)
        match(sphere, idx, bad)


@pytest.mark.parametrize("name", ["heat", "heat-igl", "exact", "dijkstra", "edge-flip"])
def test_geodesic_backends_plug_in(annulus, name: str) -> None:
    from polarinterp.backends import get_backend

    cls = get_backend("geodesic", name)
    if not cls.available():
        pytest.skip(cls.unavailable_message())
    m, f0, f1 = annulus
    # distances from the backend when it has them (else edge Dijkstra), paths from it
    r = interp(m, f0, f1, 6, backends={"geodesic": name})
    assert r.choices.stage_backends("splatter")["geodesic"].name == name
    check(m, [f0, f1], r)


@pytest.mark.parametrize("N", [1, 4])
def test_singularity_next_to_the_boundary(annulus, N: int) -> None:
    m = annulus[0]
    r = np.linalg.norm(m.V[:, :2], axis=1)
    bnd = m.topology.boundary_vertex_mask
    e = m.topology.edges
    near = np.zeros(m.n_vertices, bool)
    near[e[bnd[e[:, 0]], 1]] = True
    near[e[bnd[e[:, 1]], 0]] = True
    v = int(np.flatnonzero(near & m.interior_vertices & (r > 0.9))[0])
    f0 = design_from_indices(m, N, {v: 1}).field
    f1 = design(m, N, [((-0.7, 0, 0), 1)])
    res = interp(m, f0, f1, 8)
    check(m, [f0, f1], res)
    assert ("vertex", v) in res.segments[0].stages["matching_problem"].sources.as_list()


def test_torus_with_the_paper_choices(torus) -> None:
    f0 = design(torus, 1, [((1.5, 0, 0.4), 1), ((1.5, 0, -0.4), -1)])
    f1 = design(torus, 1, [((-1.5, 0, 0.4), 1), ((-1.5, 0, -0.4), -1)])
    r = interp(torus, f0, f1, 6, **PAPER)
    check(torus, [f0, f1], r)
    assert r.choices.stages["synchronizer"].name == "sdp"
    assert r.segments[0].statuses["reconstructor"]["residual"] < 1e-8


def test_summary_is_plain_data(sphere) -> None:
    import json

    f0 = design(sphere, 1, [((0, 0, 1), 1), ((0, 0, -1), 1)])
    f1 = design(sphere, 1, [((1, 0, 0), 1), ((-1, 0, 0), 1)])
    r = interp(sphere, f0, f1, 3)
    summary = {
        "N": r.N,
        "frames": r.n_frames,
        "keyframe_frames": r.keyframe_frames,
        "matching": [seg.transfers() for seg in r.segments],
        "timings": r.stage_times,
        "statuses": [seg.statuses for seg in r.segments],
    }
    s = json.loads(json.dumps(summary))
    assert s["frames"] == 4 and s["keyframe_frames"] == [0, 3]
    assert sum(abs(t["amount"]) for t in s["matching"][0]) == 2
    assert json.loads(json.dumps(r.matching())) == s["matching"][0]
    assert json.loads(json.dumps(r.frames_dict()))[0]["t"] == 0.0
    assert json.dumps(evaluate(r))


def test_few_to_many_singularities_stress() -> None:
    """Fig. 11: eight +1/4 split into twenty +1/4 and twelve −1/4 (pairs are created)."""
    from polarinterp.numerics.geodesics import default_geodesics

    m = TriMesh.builtin("icosphere:4")
    geo = default_geodesics(m)
    d = geo.distances([0])
    picks = []
    for _ in range(40):
        v = int(np.argmax(d))
        picks.append(v)
        d = np.minimum(d, geo.distances([v]))
    f0 = design_from_indices(m, 4, dict.fromkeys(picks[:8], 1)).field
    s1 = {**dict.fromkeys(picks[8:28], 1), **dict.fromkeys(picks[28:40], -1)}
    f1 = design_from_indices(m, 4, s1).field
    r = interp(m, f0, f1, 10)
    check(m, [f0, f1], r)
    assert np.count_nonzero(r.vertex_indices[-1]) == 32


def test_paper_preset_is_paper_yaml() -> None:
    """``PAPER`` and ``configs/paper.yaml`` make the same choices (but the Poisson
    backend, which the preset leaves to the default so a base install can use it)."""
    from pathlib import Path

    import yaml

    cfg = yaml.safe_load((Path(__file__).parents[1] / "configs" / "paper.yaml").read_text())
    assert PAPER["stages"] == cfg["stages"]
    assert PAPER["backends"] == {k: v for k, v in cfg["backends"].items() if k != "poisson"}
