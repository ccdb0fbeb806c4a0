"""The pipeline on the real shared meshes (skipped when ../shared/meshes is absent)."""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.field import NRoSyField, decompose
from polarinterp.field.design import design_from_indices
from polarinterp.io.rawfield import read_rawfield
from polarinterp.mesh import TriMesh
from polarinterp.numerics.geodesics import default_geodesics
from polarinterp.run import baseline_metrics, evaluate
from tests.conftest import shared_file
from tests.pipeline_helpers import interp, match, potentials, splat_matching


def _pair(mesh: TriMesh, N: int = 1):
    """Two designed keyframes: singularities at vertices far from the boundary and
    from each other (farthest-point sampling on edge distances)."""
    geo = default_geodesics(mesh)
    bnd = np.flatnonzero(mesh.topology.boundary_vertex_mask)
    d = geo.distances(bnd) if bnd.size else geo.distances([0])
    picks: list[int] = []
    for _ in range(8):
        v = int(np.argmax(np.where(mesh.interior_vertices, d, -1.0)))
        picks.append(v)
        d = np.minimum(d, geo.distances([v]))
    need = N * mesh.chi
    if mesh.n_boundary_loops:  # loops absorb the rest: one +1 moves in from a loop
        s0, s1 = {}, {picks[0]: 1}
    elif need == 0:  # torus: a ±1 pair appears
        s0, s1 = {}, {picks[0]: 1, picks[1]: -1}
    else:  # |need| ≤ 4 singularities of sign(need), moved to other places
        k = abs(need)
        sign = int(np.sign(need))
        s0 = dict.fromkeys(picks[:k], sign)
        s1 = dict.fromkeys(picks[k : 2 * k], sign)
    f0 = design_from_indices(mesh, N, s0).field
    f1 = design_from_indices(mesh, N, s1).field
    return f0, f1


def _boundary_agreement(mesh: TriMesh, f0: NRoSyField, f1: NRoSyField, n: int = 6) -> None:
    p0, p1 = decompose(mesh, f0), decompose(mesh, f1)
    sp = splat_matching(mesh, *match(mesh, p0.indices, p1.indices), n)
    ex = potentials(mesh, f0.N, sp, p0.psi_v, p1.psi_v, "exact")
    cg = potentials(mesh, f0.N, sp, p0.psi_v, p1.psi_v, "cg")
    assert np.abs(ex.psi_v - cg.psi_v).max() < 1e-6
    assert max(ex.residual, cg.residual) < 1e-8


@pytest.mark.parametrize("name", ["annulus.obj", "flatmesh.off", "lilium.obj", "beetle.off"])
def test_boundary_solvers_agree_on_real_meshes(name: str) -> None:
    mesh = TriMesh.from_file(shared_file(name))
    _boundary_agreement(mesh, *_pair(mesh))


@pytest.fixture(scope="module")
def lilium():
    mesh = TriMesh.from_file(shared_file("lilium.obj"))
    rf = read_rawfield(shared_file("lilium.rawfield"), normals=mesh.face_normals)
    f0 = NRoSyField.from_vectors(mesh, rf.N, rf.vectors[:, 0, :])
    return mesh, f0


def test_lilium_real_cross_field_to_a_designed_one(lilium) -> None:
    """Directional's lilium 4-RoSy (15 singularities) to a designed regular cross field.

    Singularity paths toward the boundary overlap. With plain snapping
    (``spread=False``) same-sign units land on one vertex (e.g. index −3/4), which
    principal matching cannot resolve, so mismatched frames must show such a crowded
    prescription. With spreading (the default: where a stack cannot be held) every frame
    matches.
    """
    mesh, f0 = lilium
    f1 = design_from_indices(mesh, 4, {}).field  # no singularity: the loop takes +4
    r = interp(mesh, f0, f1, 6)
    ev = evaluate(r)
    assert ev["singularities_match"], ev["mismatched_frames"]
    assert ev["index_theorem"]
    assert ev["keyframe_error"] < 1e-6 and ev["reproduction_error"] < 1e-6
    plain = {"spread": False, "sub_edge": False}  # the paper's snapping
    snap = interp(mesh, f0, f1, 6, stages={"splatter": {"name": "geodesic", "options": plain}})
    ev = evaluate(snap)
    adj = mesh.laplacian != 0
    for k in ev["mismatched_frames"]:
        bad = ev["frames"][k]["extra_singular_vertices"]
        crowded = np.flatnonzero(np.abs(snap.vertex_indices[k]) >= 2)
        assert crowded.size
        near = np.flatnonzero(np.asarray(adj[crowded].sum(axis=0)).ravel())
        assert set(bad) <= set(near) | set(crowded)
    _boundary_agreement(mesh, f0, f1)


@pytest.mark.parametrize(
    "name",
    ["hole3.off", "torus.obj", "annulus.obj", "flatmesh.off", "beetle.off", "rockerarm.obj"],
)
def test_end_to_end_on_real_meshes(name: str) -> None:
    mesh = TriMesh.from_file(shared_file(name))
    f0, f1 = _pair(mesh)
    r = interp(mesh, f0, f1, 5, stages={"boundary_optimizer": "cg"})
    ev = evaluate(r)
    assert ev["singularities_match"], ev["mismatched_frames"]
    assert ev["index_theorem"] and ev["keyframe_error"] < 1e-6
    assert ev["reproduction_error"] < 1e-6


def test_bumpy_real_cross_field_beats_the_linear_baseline() -> None:
    """Directional's bumpy 4-RoSy (8 singularities) to a designed one: our frames carry
    exactly 8 singularities, the linear baseline's middle frame many spurious ones."""
    mesh = TriMesh.from_file(shared_file("bumpy.off"))
    rf = read_rawfield(shared_file("bumpy.rawfield"), normals=mesh.face_normals)
    f0 = NRoSyField.from_vectors(mesh, rf.N, rf.vectors[:, 0, :])
    inner = np.flatnonzero(mesh.interior_vertices)
    picks = np.random.default_rng(0).choice(inner, size=8, replace=False)
    f1 = design_from_indices(mesh, 4, {int(v): 1 for v in picks}).field
    r = interp(mesh, f0, f1, 8)
    ev = evaluate(r)
    assert ev["singularities_match"] and ev["index_theorem"] and ev["keyframe_error"] < 1e-6
    assert all(f["n_singularities"] == 8 for f in ev["frames"])
    base = baseline_metrics(mesh, f0, f1, 8)
    assert max(base["n_singularities"]) > 8


def test_hole3_generator_dp_not_worse_than_greedy() -> None:
    mesh = TriMesh.from_file(shared_file("hole3.off"))
    f0, f1 = _pair(mesh)
    obj = {}
    for gen in ("dp", "greedy"):
        r = interp(mesh, f0, f1, 5, stages={"generator_solver": gen})
        assert evaluate(r)["singularities_match"]
        obj[gen] = r.segments[0].statuses["generator_solver"]["objective"]
    assert obj["dp"] <= obj["greedy"] + 1e-9
