"""Rendering without a GPU: palette, specs, camera, glyph layout, trajectories, inputs, plots."""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.render import palette
from polarinterp.render.camera import PRESETS, Camera, fit_camera, load_camera
from polarinterp.render.glyphs import (
    GlyphLayout,
    face_frames,
    glyph_layout,
    glyph_mesh,
    parse_glyphs,
    select_faces,
)
from polarinterp.render.spec import parse_frames, parse_size
from polarinterp.render.trajectories import link_trajectories, trajectory_network


# -- palette -------------------------------------------------------------------------------
def test_palette_is_a_function_of_the_index_value() -> None:
    # the same index in another N (2/8 = 1/4) has the same colour
    assert palette.index_color(palette.index_value(2, 8)) == palette.index_color(Fraction(1, 4))
    warm = [palette.index_color(Fraction(k, 4)) for k in (1, 2, 4, 8, 16)]
    cool = [palette.index_color(Fraction(-k, 4)) for k in (1, 2, 4, 8, 16)]
    for c in warm:
        assert c[0] > c[2]  # positive: warm
    for c in cool:
        assert c[2] > c[0]  # negative: cool
    # deeper with |I|: darker (sum of channels decreasing), all distinct
    for ramp in (warm, cool):
        sums = [sum(c) for c in ramp]
        assert sums == sorted(sums, reverse=True) and len(set(ramp)) == len(ramp)
    # distinct up to |index| = 4 in steps of 1/4, saturating beyond
    steps = [palette.index_color(Fraction(k, 4)) for k in range(-16, 17) if k]
    assert len(set(steps)) == len(steps)
    assert palette.index_color(Fraction(5)) == palette.index_color(Fraction(4))
    with pytest.raises(ValueError):
        palette.index_color(0)


def test_palette_colours_are_not_scene_greys() -> None:
    greys = [palette.SURFACE, palette.GLYPH, palette.LOOP_ZERO, palette.BACKGROUND]
    for k in (-8, -4, -2, -1, 1, 2, 4, 8):
        c = palette.index_color(Fraction(k, 4))
        assert max(c) - min(c) > 60, c  # saturated
        assert c not in greys
        assert palette.trajectory_color(Fraction(k, 4)) != c


def test_format_index() -> None:
    assert palette.format_index(Fraction(1, 4)) == "+1/4"
    assert palette.format_index(Fraction(-2, 4)) == "−1/2"
    assert palette.format_index(Fraction(8, 4)) == "+2"


# -- specs ---------------------------------------------------------------------------------
def test_parse_frames() -> None:
    assert parse_frames("all", 4) == [0, 1, 2, 3]
    assert parse_frames("none", 4) == []
    assert parse_frames("0,10,20", 51) == [0, 10, 20]
    assert parse_frames("::5", 11) == [0, 5, 10]
    assert parse_frames("2:4, -1, 0", 11) == [0, 2, 3, 10]
    assert parse_frames("10,2,2", 11) == [2, 10]


@pytest.mark.parametrize("spec", ["11", "-12", "a", "1:2:0", "5:1", "1,,2", "1.5", ""])
def test_parse_frames_errors(spec: str) -> None:
    with pytest.raises(InputError, match="--frames"):
        parse_frames(spec, 11)


def test_parse_size() -> None:
    assert parse_size("1280x960") == (1280, 960)
    assert parse_size("640X480") == (640, 480)
    for bad in ("1280", "x960", "0x10", "10x10", "99999x100", "12.5x100", "-640x480"):
        with pytest.raises(InputError, match="--size"):
            parse_size(bad)


def test_parse_glyphs() -> None:
    assert parse_glyphs("density") == "density"
    assert parse_glyphs("ALL") == "all"
    assert parse_glyphs("500") == 500
    for bad in ("-1", "many"):
        with pytest.raises(InputError, match="--glyphs"):
            parse_glyphs(bad)


# -- camera --------------------------------------------------------------------------------
def test_camera_matrices_are_look_at_and_perspective() -> None:
    cam = Camera((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 60.0)
    V = cam.view_matrix()
    assert np.allclose(V[:3, :3], np.eye(3)) and np.allclose(V[:3, 3], [0, 0, -5])
    # the target projects to the centre, a point on the top edge of the frustum to row 0
    px = cam.project(
        np.array([[0.0, 0.0, 0.0], [0.0, 5 * math.tan(math.radians(30)), 0.0]]), 200, 100
    )
    assert np.allclose(px[0], [100, 50]) and np.allclose(px[1], [100, 0])
    assert np.isnan(cam.project(np.array([[0.0, 0.0, 10.0]]), 200, 100)).all()


@pytest.mark.parametrize("preset", PRESETS)
def test_fitted_camera_shows_every_vertex(preset: str) -> None:
    mesh = TriMesh.builtin("torus")
    cam = fit_camera(mesh.V, 640, 400, preset)
    px = cam.project(mesh.V, 640, 400)
    assert np.all(np.isfinite(px))
    assert px[:, 0].min() >= 0 and px[:, 0].max() <= 640
    assert px[:, 1].min() >= 0 and px[:, 1].max() <= 400
    # and the fit is tight: the mesh spans most of the width or the height
    span = max(np.ptp(px[:, 0]) / 640, np.ptp(px[:, 1]) / 400)
    assert span > 0.8


def test_auto_camera_looks_at_a_flat_mesh_from_above() -> None:
    mesh = TriMesh.builtin("disk")  # in the z = 0 plane
    cam = fit_camera(mesh.V, 640, 480, "auto")
    _, _, back = cam.frame()
    assert abs(abs(back[2]) - 1) < 1e-9


def test_camera_file_round_trip_and_errors(tmp_path: Path) -> None:
    cam = Camera((1.0, 2.0, 3.0), (0.0, 0.5, 0.0), (0.0, 0.0, 1.0), 35.0)
    p = tmp_path / "cam.json"
    cam.save(p)
    assert load_camera(p) == cam
    # polyscope's own view JSON is read too
    ps_json = {
        "viewMat": cam.view_matrix().reshape(-1).tolist(),
        "fov": 35.0,
        "projectionMode": "Perspective",
        "viewCenter": [0.0, 0.5, 0.0],
    }
    q = tmp_path / "ps.json"
    q.write_text(json.dumps(ps_json))
    back = load_camera(q)
    assert np.allclose(back.view_matrix(), cam.view_matrix()) and back.fov_deg == 35.0
    bad = {
        "missing.json": None,
        "notjson.json": "{",
        "format.json": json.dumps({"format": "x"}),
        "eye.json": json.dumps(dict(cam.to_dict(), eye=[1, 2])),
        "key.json": json.dumps(dict(cam.to_dict(), zoom=2)),
        "parallel.json": json.dumps(dict(cam.to_dict(), up=[1.0, 1.5, 3.0])),
        "far.json": json.dumps(dict(cam.to_dict(), eye=[1e308, 0, 0])),  # overflowed later
        "psfov.json": json.dumps(dict(ps_json, fov=-5.0)),  # named the camera, not the file
    }
    for name, text in bad.items():
        f = tmp_path / name
        if text is not None:
            f.write_text(text)
        with pytest.raises(InputError, match=name):
            load_camera(f)


# -- glyphs --------------------------------------------------------------------------------
def test_select_faces_is_a_deterministic_poisson_disk() -> None:
    mesh = TriMesh.builtin("icosphere:4")
    c, _, _ = face_frames(mesh.V, mesh.F)
    h = 0.2
    sel = select_faces(c, h)
    assert np.array_equal(sel, select_faces(c, h))
    from scipy.spatial import cKDTree

    d, _ = cKDTree(c[sel]).query(c[sel], k=2)
    assert d[:, 1].min() >= h  # pairwise at least h apart
    d_all, _ = cKDTree(c[sel]).query(c)
    assert d_all.max() < h  # maximal: every face within h of a chosen one


def test_glyph_layout_modes() -> None:
    mesh = TriMesh.builtin("icosphere:4")
    V, F = mesh.V, mesh.F
    edge = mesh.mean_edge_length
    assert len(glyph_layout(V, F, "all", 1e-3, edge).faces) == mesh.n_faces
    assert len(glyph_layout(V, F, 0, 1e-3, edge).faces) == 0
    some = glyph_layout(V, F, 300, 1e-3, edge)
    assert 200 < len(some.faces) <= 300
    # density: every face when the faces are bigger than the glyph spacing on screen
    assert len(glyph_layout(V, F, "density", 1e-4, edge).faces) == mesh.n_faces
    fewer = glyph_layout(V, F, "density", 0.02, edge)
    assert len(fewer.faces) < mesh.n_faces / 4


@pytest.mark.parametrize("N", [1, 2, 4, 6])
def test_glyph_mesh_draws_the_n_directions(N: int) -> None:
    c = np.zeros((1, 3))
    n = np.array([[0.0, 0.0, 1.0]])
    u = np.array([[1.0, 0.0, 0.0]])
    lay = GlyphLayout(np.array([0]), half_length=1.0, radius=0.01, lift=0.0)
    V, F = glyph_mesh(N, c, n, u, lay)
    assert V[:, 2].max() == 0 and F.max() < len(V)
    far = V[np.linalg.norm(V, axis=1) > 0.9]
    ang = np.sort(np.mod(np.arctan2(far[:, 1], far[:, 0]), 2 * np.pi))
    if N == 1:
        # an arrow along +x: its tip is the farthest point, on the x axis
        tip = V[np.argmax(V[:, 0])]
        assert np.allclose(tip, [1, 0, 0])
        assert V[:, 0].min() == pytest.approx(-1.0)
    else:
        expect = np.arange(N) * 2 * np.pi / N
        for a in expect:
            assert np.min(np.abs(np.angle(np.exp(1j * (ang - a))))) < 0.02
        assert len(F) == 2 * N
    # invisible faces get no glyph
    V0, F0 = glyph_mesh(N, c, n, u, lay, np.array([False]))
    assert len(V0) == 0 and len(F0) == 0


# -- trajectories --------------------------------------------------------------------------
def test_trajectories_link_nearest_same_index() -> None:
    V = np.array([[float(i), 0.0, 0.0] for i in range(10)])
    frames = [{0: 1, 9: -1}, {1: 1, 8: -1}, {2: 1, 8: -1, 5: 2}, {3: 1}]
    tr = link_trajectories(frames, V, 4, max_jump=1.5)
    by_start = {(t.frames[0], t.vertices[0]): t for t in tr}
    assert by_start[(0, 0)].vertices == (0, 1, 2, 3) and by_start[(0, 0)].index == Fraction(1, 4)
    assert by_start[(0, 9)].vertices == (9, 8, 8) and by_start[(0, 9)].frames == (0, 1, 2)
    assert by_start[(2, 5)].vertices == (5,)  # a new index-2/4 site: its own trajectory
    _, edges, idx = trajectory_network(tr, V)
    assert len(edges) == 3 + 1  # 0-1-2-3 and 9-8 (8-8 is no edge)
    assert idx.count(Fraction(1, 4)) == 3
    # beyond max_jump nothing is linked (a singularity staying on its vertex still is)
    short = link_trajectories(frames, V, 4, max_jump=0.5)
    assert [t.vertices for t in short if len(t.frames) > 1] == [(8, 8)]


# -- plots (matplotlib only) ---------------------------------------------------------------
def test_plots_degrade_without_baseline(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from polarinterp.render.inputs import FrameSeries, RenderInput
    from polarinterp.render.plots import baseline_series, write_plots

    mesh = TriMesh.builtin("icosphere:1")
    n = 3
    vec = np.zeros((n, mesh.n_faces, 3))
    series = FrameSeries(
        "polar",
        4,
        np.linspace(0, 1, n),
        vec,
        np.ones((n, mesh.n_faces)),
        [{0: 1}] * n,
        np.zeros((n, 0), dtype=np.int64),
    )
    report = {
        "metrics": {"per_step_mean": [0.1, 0.2], "per_step_max": [0.3, 0.4]},
        "baseline": None,
        "timings": {"total": 1.0, "stages": {}, "setup": {"mesh": 0.1}},
    }
    notes: list[str] = []
    out = write_plots(RenderInput(mesh, series, report=report), tmp_path / "plots", notes)
    assert sorted(p.name for p in out) == ["angle_change.png", "singularities.png", "timings.png"]
    assert len(notes) == 2 and all("baseline" in s for s in notes)
    notes.clear()
    write_plots(RenderInput(mesh, series, report={}), tmp_path / "p2", notes)
    assert any("timings" in s for s in notes) and any("per_step_mean" in s for s in notes)
    segs = [
        {"n_singularities": [1, 2, 3], "per_step_mean": [0.1, 0.2]},
        {"n_singularities": [3, 4], "per_step_mean": [0.3]},
    ]
    assert baseline_series({"baseline": segs}, "n_singularities").tolist() == [1, 2, 3, 4]
    assert baseline_series({"baseline": segs}, "per_step_mean").tolist() == [0.1, 0.2, 0.3]


def test_docs_palette_table_is_the_palette() -> None:
    from conftest import REPO

    text = (REPO / "docs" / "render.md").read_text(encoding="utf-8")
    head = next(ln for ln in text.splitlines() if ln.startswith("| index |"))
    rgb = next(ln for ln in text.splitlines() if ln.startswith("| sRGB |"))
    idx = [c.strip().replace("−", "-") for c in head.strip("|").split("|")[1:]]
    cols = [c.strip() for c in rgb.strip("|").split("|")[1:]]
    assert len(idx) == len(cols) >= 6
    for i, c in zip(idx, cols, strict=True):
        assert str(palette.index_color(Fraction(i))) == c, i


def test_timing_bars_add_up_to_the_reported_total(tmp_path) -> None:
    """The bars of timings.png account for the whole run, as report.json's timings do."""
    import json

    from polarinterp.render.plots import timing_bars
    from polarinterp.run.runner import run_config

    out = tmp_path / "out"
    out.mkdir()
    from polarinterp.config import parse_config
    from polarinterp.run.outputs import write_outputs

    res = run_config(parse_config({
        "mesh": "icosphere:2", "N": 1, "frames": 4,
        "keyframes": [{"design": {"method": "smoothest"}},
                      {"design": {"method": "smoothest",
                                  "constraints": [{"face": 3, "angle": 1.0}]}}],
    }, source="<bars>"))  # fmt: skip
    write_outputs(res, out)
    t = json.loads((out / "report.json").read_text())["timings"]
    labels, secs, _ = timing_bars(t)
    assert "runner (glue)" in labels and "output (files)" in labels
    assert sum(secs) == pytest.approx(t["total"], rel=0.05)
