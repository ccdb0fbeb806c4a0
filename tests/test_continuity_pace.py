"""The splatter's pace (docs/continuity.md, rule 5): units turn the field evenly in time.

A unit of index crossing edge ``e`` turns the field by ``(2π/N) β_e``, which depends on
the mesh's connectivity, not on the edge's length; at constant arc-length speed a unit
crossing short edges turns the field several times faster per frame. ``pace: field``
(the default) moves every unit at constant speed in the rotation its crossings cause.
Also: plain units half-way across an edge keep their sub-edge offset
(``numerics.subedge.UPFRONT_EXCESS``).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import shared_file
from polarinterp.plugins.splatter import GeodesicSplatterOptions, splat

from polarinterp.config.load import parse_config
from polarinterp.errors import InputError
from polarinterp.field.design import design_from_indices
from polarinterp.mesh import TriMesh
from polarinterp.mesh.generate import torus
from polarinterp.numerics.subedge import crossing_rotation, detail_offsets, path_edges
from polarinterp.run import interpolate, run_config
from polarinterp.run.metrics import evaluate
from polarinterp.testing.keyframes import random_keyframe
from tests.pipeline_helpers import case

NU, NV = 48, 24


def warped_torus() -> TriMesh:
    """The built-in torus's connectivity with its major angle warped ``u − 0.8 sin u``:
    edges along ``u`` 20 times shorter near ``u = 0`` than near ``u = π``."""
    _, F = torus(1.0, 0.4, NU, NV)
    u = 2.0 * np.pi * np.arange(NU) / NU
    uu, vv = np.meshgrid(u - 0.8 * np.sin(u), 2.0 * np.pi * np.arange(NV) / NV, indexing="ij")
    rho = 1.0 + 0.4 * np.cos(vv)
    V = np.stack([rho * np.cos(uu), rho * np.sin(uu), 0.4 * np.sin(vv)], axis=-1).reshape(-1, 3)
    return TriMesh(V, F, source="warped torus")


def _pace(pace: str) -> dict:
    return {"splatter": {"name": "geodesic", "options": {"pace": pace}}}


def test_crossing_rotation_is_the_offset_of_one_crossing_and_ignores_edge_length() -> None:
    warped, plain = warped_torus(), TriMesh.builtin("torus")
    np.testing.assert_array_equal(warped.F, plain.F)
    edges = np.array([0, 5, 5, 700, 1500])
    rot = crossing_rotation(warped, edges)
    assert rot[1] == rot[2] and np.all(rot > 0)
    for N in (1, 4):  # a whole unit on one edge: the detail offset of the runner
        W = sp.csr_matrix((np.ones(edges.size), (np.arange(edges.size), edges)),
                          shape=(edges.size, warped.n_edges))  # fmt: skip
        off = detail_offsets(warped, N, W) * N / (2.0 * np.pi)
        expect = np.mean(np.abs(off - np.median(off, axis=1, keepdims=True)), axis=1)
        np.testing.assert_allclose(rot, expect, rtol=1e-9)
    # the same connectivity with other edge lengths: the same rotations (the cause)
    np.testing.assert_allclose(crossing_rotation(plain, edges), rot, rtol=1e-9)


def test_path_edges_joins_consecutive_vertices() -> None:
    m = TriMesh.builtin("torus")
    E = m.topology.edges
    path = np.array([E[3, 0], E[3, 1], E[3, 1]])
    np.testing.assert_array_equal(path_edges(m, path), [3, -1])
    with pytest.raises(ValueError, match="not joined"):
        path_edges(m, np.array([0, NV * NU // 2]))


def test_pace_is_validated() -> None:
    c = case("torus")
    with pytest.raises(InputError, match="pace"):
        splat(c.mesh, c.problem.sources, c.problem.targets, np.asarray(c.matching.plan), 4,
              pace="speed")  # fmt: skip
    assert GeodesicSplatterOptions().pace == "field"
    with pytest.raises(ValueError):
        GeodesicSplatterOptions(pace="speed")


def test_field_pace_snaps_the_same_vertices_in_another_order_of_time() -> None:
    """Both paces move every unit along the same path from the same start to the same
    end; only when each vertex is reached differs."""
    c = case("torus")
    args = (c.mesh, c.problem.sources, c.problem.targets, np.asarray(c.matching.plan), 12)
    arc = splat(*args, sub_edge=True, pace="arc")
    field = splat(*args, sub_edge=True, pace="field")
    np.testing.assert_array_equal(arc.vertex_indices[[0, -1]], field.vertex_indices[[0, -1]])
    assert [p.tolist() for p in arc.paths] == [p.tolist() for p in field.paths]
    assert np.abs(field.sub_edge.toarray()).max() <= 0.5 + 1e-12


def test_over_its_budget_field_pace_goes_by_arc_length(monkeypatch) -> None:
    import polarinterp.plugins.splatter as spl

    c = case("torus")
    args = (c.mesh, c.problem.sources, c.problem.targets, np.asarray(c.matching.plan), 2)
    assert splat(*args, pace="field").pace == "field"
    arc = splat(*args, sub_edge=True, pace="arc")
    edges = np.concatenate([path_edges(c.mesh, p) for p in arc.paths])
    assert np.unique(edges[edges >= 0]).size > 3  # more than the budget n + 1 below
    monkeypatch.setattr(spl, "PACE_WORK", 0)
    over = splat(*args, sub_edge=True, pace="field")
    assert over.pace == arc.pace == "arc"
    np.testing.assert_array_equal(over.vertex_indices, arc.vertex_indices)
    assert (over.sub_edge != arc.sub_edge).nnz == 0


def test_a_unit_crossing_short_edges_turns_the_field_evenly() -> None:
    """One +1 travelling through the dense part of the warped torus (the −1 stays): at
    constant arc-length speed the first steps turn the field 3 times more than the
    median; at the default pace every step within 1.3 times."""
    m = warped_torus()

    def vid(i: int, j: int) -> int:
        return (i % NU) * NV + j

    f0 = design_from_indices(m, 1, {vid(4, 0): 1, vid(NU // 2, 12): -1}).field
    f1 = design_from_indices(m, 1, {vid(20, 0): 1, vid(NU // 2, 12): -1}).field
    arc = evaluate(interpolate(m, f0, f1, 20, stages=_pace("arc")))
    res = interpolate(m, f0, f1, 20)
    new = evaluate(res)
    assert arc["forced_generator_changes"] == new["forced_generator_changes"] == []
    assert arc["spike_ratio"] > 2.5
    assert new["spike_ratio"] <= 1.3, new["per_step_mean"]
    assert new["singularities_match"], new["mismatched_frames"]
    assert res.choices.stages["splatter"].options["pace"] == "field"
    assert res.segments[0].statuses["splatter"]["pace"] == "field"  # within its budget


def test_rockerarm_run_of_the_known_limit_has_no_spike() -> None:
    """The random rockerarm pair (N = 1, 40 frames, smoothest, seed 0) whose spike ratio
    was 3.00: a −1 crossing two short edges with large crossing rotations."""
    path = str(shared_file("rockerarm.obj"))
    mesh = TriMesh.load(path)
    rng = np.random.default_rng(0)
    kfs = [random_keyframe(mesh, 1, "smoothest", rng) for _ in range(2)]
    data = {"mesh": path, "N": 1, "frames": 40, "keyframes": kfs, "seed": 0}
    arc = run_config(parse_config(dict(data, stages=_pace("arc")))).metrics
    new = run_config(parse_config(data)).metrics
    assert arc["spike_ratio"] > 2.9  # the case is the one reported
    assert new["spike_ratio"] <= 1.5, new["per_step_mean"]
    assert new["singularities_match"] and new["forced_generator_changes"] == []


def test_plain_units_half_way_keep_their_sub_edge_offsets() -> None:
    """A ±1 pair travelling on the built-in torus (N = 1, 40 frames): its offsets put an
    edge at up to 2.1 π/N before legalisation; dropping them from 1.5 π/N on (13–16 of
    39 frames) made the field stutter (spike ratio 2.5 by arc length, 4.1 by field)."""
    rng = np.random.default_rng(0)
    mesh = TriMesh.builtin("torus")
    kfs = [random_keyframe(mesh, 1, "prescribed", rng) for _ in range(2)]
    res = run_config(parse_config({"mesh": "torus", "N": 1, "frames": 40, "keyframes": kfs}))
    legal = res.segments[0].statuses["detail_interpolator"]["legalization"]
    assert legal.get("sub_edge_dropped", []) == [] and legal["failed_frames"] == []
    m = res.metrics
    assert m["spike_ratio"] <= 1.5, m["per_step_mean"]
    assert m["singularities_match"]


@pytest.mark.parametrize("nf", [1, 2, 7, 10])
def test_crossing_deviation_is_the_mean_absolute_deviation_bit_for_bit(nf: int) -> None:
    """``_deviation`` (one partition, deviations in place) gives the same doubles as
    ``mean |β − median β|`` written out, for odd and even face counts and with faces
    grouped along boundary loops."""
    from types import SimpleNamespace

    from polarinterp.numerics.subedge import _deviation

    rng = np.random.default_rng(nf)
    for groups in (np.arange(nf), np.sort(rng.integers(0, max(nf // 2, 1), nf))):
        rows = rng.normal(size=(5, int(groups.max()) + 1)) * np.exp(rng.normal(size=(5, 1)))
        rows[0] = 0.0
        full = rows[:, groups]
        expect = np.mean(np.abs(full - np.median(full, axis=1, keepdims=True)), axis=1)
        got = _deviation(SimpleNamespace(face_group=groups), rows)  # type: ignore[arg-type]
        np.testing.assert_array_equal(got, expect)
        assert got[0] == 0.0


def test_crossing_rotation_on_a_mesh_with_boundary_is_the_offsets_deviation() -> None:
    """On a mesh whose boundary faces share a reduced index, the rotation is the mean
    absolute deviation of the crossing's offset over all faces."""
    m = TriMesh.builtin("annulus:12")
    edges = np.flatnonzero(m.interior_edges)[::37]
    rot = crossing_rotation(m, edges)
    W = sp.csr_matrix((np.ones(edges.size), (np.arange(edges.size), edges)),
                      shape=(edges.size, m.n_edges))  # fmt: skip
    off = detail_offsets(m, 1, W) / (2.0 * np.pi)
    expect = np.mean(np.abs(off - np.median(off, axis=1, keepdims=True)), axis=1)
    np.testing.assert_allclose(rot, expect, rtol=1e-9)


def test_an_edge_to_a_loop_goes_at_its_paths_rate_per_unit_length() -> None:
    """Its crossing turns the field through eq. 6, not its β_e (0 when both its faces are
    in the loop's face group: the unit crossed it in about one frame)."""
    from polarinterp.plugins.splatter import _path_measures

    m = TriMesh.builtin("disk:12")
    A, vl = m.vertex_adjacency, m.topology.vertex_loop
    inner = m.interior_vertices

    def ring(u: int) -> np.ndarray:
        return A.indices[A.indptr[u] : A.indptr[u + 1]]

    v = next(int(u) for u in np.flatnonzero(inner) if (vl[ring(u)] >= 0).any())
    b = int(ring(v)[vl[ring(v)] >= 0][0])
    w = int(next(u for u in ring(v) if inner[u] and not (vl[ring(u)] >= 0).any()))
    path = np.array([b, v, w])
    (s,), used = _path_measures(m, [path], "field", 10)
    assert used == "field"
    arc = np.linalg.norm(np.diff(m.V[path], axis=0), axis=1)
    np.testing.assert_allclose(s[1] / (s[2] - s[1]), arc[0] / arc[1], rtol=1e-12)
    (s_only,), _ = _path_measures(m, [path[:2]], "field", 10)  # only an edge to a loop
    np.testing.assert_allclose(s_only, [0.0, arc[0]])  # arc length


def test_a_unit_leaving_a_loop_over_an_edge_without_rotation_is_continuous() -> None:
    data = {
        "mesh": str(shared_file("flatmesh.off")), "N": 1, "frames": 60,
        "keyframes": [
            {"design": {"method": "prescribed", "singularities": [{"vertex": 1566, "index": 1}]}},
            {"design": {"method": "prescribed", "singularities": [{"vertex": 511, "index": -1}]}},
        ],
    }  # fmt: skip
    m = run_config(parse_config(data)).metrics
    assert m["singularities_match"] and m["spike_ratio"] < 2.0  # 12.7 by β_e (arc: 1.39)
