"""``polarinterp render`` and the viewer on built-in meshes: the pictures themselves.

Rendering runs offscreen (polyscope's EGL backend on Mesa); a machine without EGL skips
these tests with polyscope's reason (``-ra`` shows it).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from polarinterp.cli import main
from polarinterp.errors import BackendUnavailableError
from polarinterp.render import palette
from polarinterp.render.camera import Camera, fit_camera, load_camera
from polarinterp.render.captions import band_height
from polarinterp.render.inputs import load_run
from polarinterp.render.scene import vertex_normals

W, H = 480, 400
VIEW_H = H - band_height(H)


@pytest.fixture(scope="module")
def ps():
    from polarinterp.render.backend import polyscope_offscreen

    try:
        return polyscope_offscreen()
    except BackendUnavailableError as err:
        pytest.skip(f"offscreen rendering unavailable: {err}")


def _run(out: Path, *args: str) -> Path:
    assert main(["run", *args, "-o", str(out), "-q", "--baseline-frames"]) == 0
    return out


@pytest.fixture(scope="module")
def example_run(tmp_path_factory) -> Path:
    return _run(tmp_path_factory.mktemp("ex") / "out", "--example")


@pytest.fixture(scope="module")
def disk_run(tmp_path_factory) -> Path:
    return _run(tmp_path_factory.mktemp("disk") / "out", str(REPO / "configs" / "fig13-disk.yaml"))


def render(capsys, *argv: str) -> tuple[int, str]:
    rc = main(["render", *argv])
    return rc, capsys.readouterr().err


def png(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        assert im.mode == "RGB"
        return np.asarray(im).copy()


def oblique_camera(tmp: Path, V: np.ndarray) -> tuple[Path, Camera]:
    """A camera as the viewer would save it: from above-front-right, fitted to the mesh."""
    fit = fit_camera(V, W, VIEW_H, "front")
    d = float(np.linalg.norm(np.subtract(fit.eye, fit.target)))
    t = np.asarray(fit.target)
    direction = np.array([0.45, 0.55, 0.7]) / np.linalg.norm([0.45, 0.55, 0.7])
    cam = Camera(tuple(t + 1.05 * d * direction), tuple(t), (0.0, 1.0, 0.0), fit.fov_deg)
    path = tmp / "camera.json"
    cam.save(path)
    return path, cam


def sphere_pixels(run: Path, cam: Camera, V: np.ndarray) -> np.ndarray:
    """Radius in pixels of the singularity sphere drawn at each vertex (that picture)."""
    from polarinterp.render.pictures import Renderer, RenderOptions

    inp = load_run(run)
    r = Renderer(inp, RenderOptions(size=(W, H), camera=cam), [0])
    radius = r.scene.sphere_radius
    r.close()
    return radius / np.array([cam.pixel_size(d, VIEW_H) for d in cam.depth(V)])


def check_palette_pixels(
    view: np.ndarray,
    cam: Camera,
    V: np.ndarray,
    F: np.ndarray,
    N: int,
    sings: dict[int, int],
    loops: dict[int, tuple[np.ndarray, int]],
    r_px: np.ndarray,
) -> int:
    """Every singularity's colour near its projection, and palette colours nowhere else.

    Returns the number of visible singularities checked.
    """
    px = cam.project(V, W, VIEW_H)
    vn = vertex_normals(V, F)
    to_eye = np.asarray(cam.eye) - V
    facing = np.einsum("ij,ij->i", vn, to_eye) / np.linalg.norm(to_eye, axis=1)
    rows, cols = np.mgrid[0:VIEW_H, 0:W]
    centres = np.c_[cols.ravel() + 0.5, rows.ravel() + 0.5]
    flat = view.reshape(-1, 3)
    values = {Fraction(I, N) for I in sings.values()} | {Fraction(I, N) for _, I in loops.values()}
    every = {Fraction(k, N) for k in range(-4 * N, 4 * N + 1) if k}
    packed = (flat[:, 0].astype(np.int32) << 16) | (flat[:, 1].astype(np.int32) << 8) | flat[:, 2]
    present = set(np.unique(packed).tolist())
    checked = 0
    for x in every:
        r, g, b = palette.index_color(x)
        code = (r << 16) | (g << 8) | b
        if x not in values:
            assert code not in present, f"colour of index {x} drawn, but no site has it"
            continue
        hit = packed == code
        allowed = np.zeros(len(flat), dtype=bool)
        for v, I in sings.items():
            if Fraction(I, N) != x:
                continue
            d = np.linalg.norm(centres - px[v], axis=1)
            near = d <= r_px[v] + 2.0
            allowed |= near
            if facing[v] > 0.35:  # clearly visible: its colour must be there
                assert np.count_nonzero(hit & near) >= 3, f"vertex {v} (index {x}) not drawn"
                checked += 1
        for lp, I in loops.values():
            if Fraction(I, N) != x:
                continue
            lp_px = px[lp]
            seg = np.max(np.linalg.norm(lp_px - np.roll(lp_px, 1, axis=0), axis=1))
            from scipy.spatial import cKDTree

            d, _ = cKDTree(lp_px).query(centres)
            near = d <= seg / 2 + 6.0
            allowed |= near
            assert np.count_nonzero(hit & near) > 20, f"loop of index {x} not highlighted"
        stray = hit & ~allowed
        assert not stray.any(), (
            f"{np.count_nonzero(stray)} pixels of index {x}'s colour away from every site "
            f"of that index (first at {centres[np.flatnonzero(stray)[0]]})"
        )
    return checked


def _loops(inp, k: int, series=None) -> dict[int, tuple[np.ndarray, int]]:
    s = series or inp.polar
    _, li = s.singularities(inp.mesh, k)
    return {
        b: (np.asarray(lp), int(li[b]))
        for b, lp in enumerate(inp.mesh.boundary_loops)
        if li[b] != 0
    }


# -- the pictures ---------------------------------------------------------------------------
def test_singularities_drawn_at_their_projections(ps, example_run, tmp_path, capsys) -> None:
    inp = load_run(example_run)
    cam_path, cam = oblique_camera(tmp_path, inp.mesh.V)
    out = tmp_path / "pics"
    rc, err = render(
        capsys,
        str(example_run),
        "-o",
        str(out),
        "--camera",
        str(cam_path),
        "--size",
        f"{W}x{H}",
        "-q",
    )
    assert rc == 0, err
    assert load_camera(out / "camera.json") == cam
    # polyscope renders with exactly the camera's matrices
    assert np.allclose(ps.get_camera_view_matrix(), cam.view_matrix(), atol=1e-5)
    r_px = sphere_pixels(example_run, cam, inp.mesh.V)
    checked = 0
    for k in range(inp.polar.n_frames):
        img = png(out / f"frame_{k:04d}.png")
        assert img.shape == (H, W, 3)
        sings, _ = inp.polar.singularities(inp.mesh, k)
        checked += check_palette_pixels(
            img[:VIEW_H], cam, inp.mesh.V, inp.mesh.F, 4, sings, {}, r_px
        )
    assert checked >= inp.polar.n_frames  # clearly visible singularities were checked


def test_loops_and_negative_indices(ps, disk_run, tmp_path, capsys) -> None:
    inp = load_run(disk_run)
    cam_path, cam = oblique_camera(tmp_path, inp.mesh.V)
    out = tmp_path / "pics"
    rc, err = render(
        capsys, str(disk_run), "-o", str(out), "--camera", str(cam_path), "--size", f"{W}x{H}", "-q"
    )
    assert rc == 0, err
    r_px = sphere_pixels(disk_run, cam, inp.mesh.V)
    seen_loop = seen_negative = False
    for k in range(inp.polar.n_frames):
        img = png(out / f"frame_{k:04d}.png")
        sings, _ = inp.polar.singularities(inp.mesh, k)
        loops = _loops(inp, k)
        seen_loop |= bool(loops)
        seen_negative |= any(i < 0 for i in sings.values())
        check_palette_pixels(img[:VIEW_H], cam, inp.mesh.V, inp.mesh.F, 4, sings, loops, r_px)
    assert seen_loop and seen_negative


def _synthetic_run(src: Path, dst: Path) -> tuple[Path, np.ndarray]:
    """Three frames: frame 0 of ``src``, the same with some faces rotated, frame 0 again."""
    dst.mkdir()
    a = dict(np.load(src / "field.npz"))
    V, F = a["V"], a["F"]
    c = V[F].mean(axis=1)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    v0 = a["vectors"][0]
    changed = np.flatnonzero((c[:, 0] > 0.25) & (c[:, 1] > -0.3))
    v1 = v0.copy()
    u, w = v0[changed], np.cross(n[changed], v0[changed])
    v1[changed] = np.cos(0.5) * u + np.sin(0.5) * w
    a["vectors"] = np.stack([v0, v1, v0])
    a["magnitudes"] = np.stack([a["magnitudes"][0]] * 3)
    a["times"] = np.array([0.0, 0.5, 1.0])
    np.savez(dst / "field.npz", **a)
    s = json.loads((src / "singularities.json").read_text())
    fr = s["frames"][0]
    s["frames"] = [dict(fr, t=t) for t in (0.0, 0.5, 1.0)]
    (dst / "singularities.json").write_text(json.dumps(s))
    return dst, changed


def test_frames_differ_where_the_field_changes_only(ps, example_run, tmp_path, capsys) -> None:
    run, changed = _synthetic_run(example_run, tmp_path / "syn")
    out = tmp_path / "pics"
    rc, err = render(
        capsys,
        str(run),
        "-o",
        str(out),
        "--camera",
        "front",
        "--size",
        f"{W}x{H}",
        "--glyphs",
        "all",
        "-q",
    )
    assert rc == 0, err
    v0, v1, v2 = (png(out / f"frame_{k:04d}.png")[:VIEW_H] for k in range(3))
    assert np.array_equal(v0, v2)  # same field, same picture
    diff = np.any(v0 != v1, axis=2)
    assert diff.any()
    inp = load_run(run)
    cam = load_camera(out / "camera.json")
    V, F = inp.mesh.V, inp.mesh.F
    c = V[F].mean(axis=1)
    from polarinterp.render.pictures import Renderer, RenderOptions

    r = Renderer(inp, RenderOptions(size=(W, H), camera=cam, glyphs="all"), [0])
    half = r.scene.layout.half_length
    r.close()
    pc = cam.project(c[changed], W, VIEW_H)
    reach = half / np.array([cam.pixel_size(d, VIEW_H) for d in cam.depth(c[changed])]) + 3
    from scipy.spatial import cKDTree

    rows, cols = np.nonzero(diff)
    pts = np.c_[cols + 0.5, rows + 0.5]
    # each changed pixel lies within glyph reach of some changed face
    tree = cKDTree(pc)
    ok = np.zeros(len(pts), dtype=bool)
    for r in np.unique(np.round(reach, 1)):
        ok |= np.isfinite(tree.query(pts, distance_upper_bound=r)[0])
    assert ok.all(), f"{np.count_nonzero(~ok)} pixels changed away from every changed face"
    # and every clearly visible changed face did change pixels
    nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])[changed]
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    to_eye = np.asarray(cam.eye) - c[changed]
    facing = np.einsum("ij,ij->i", nrm, to_eye) / np.linalg.norm(to_eye, axis=1) > 0.5
    dd, _ = cKDTree(pts).query(pc[facing])
    assert facing.sum() > 5 and np.all(dd <= reach[facing])


def test_gif_has_every_frame_and_images_are_deterministic(
    ps, example_run, tmp_path, capsys
) -> None:
    from PIL import Image, ImageSequence

    a, b = tmp_path / "a", tmp_path / "b"
    rc, err = render(capsys, str(example_run), "-o", str(a), "--gif", "--size", "320x240", "-q")
    assert rc == 0, err
    with Image.open(a / "animation.gif") as gif:
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)]
        assert len(frames) == load_run(example_run).polar.n_frames == 11
        assert gif.size == (320, 240)
    # the GIF keeps the index colours exactly where the PNG frames have them
    c = np.asarray(palette.index_color(Fraction(1, 4)), dtype=np.uint8)
    for k in (0, 7):
        in_png = np.all(png(a / f"frame_{k:04d}.png") == c, axis=2)
        assert in_png.any() and np.all(np.all(frames[k] == c, axis=2)[in_png])
    # the same inputs in another process: byte-identical pictures
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "polarinterp",
            "render",
            str(example_run),
            "-o",
            str(b),
            "--gif",
            "--size",
            "320x240",
            "-q",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    # consecutive frames of a moving field differ
    assert not np.array_equal(png(a / "frame_0004.png"), png(a / "frame_0005.png"))


def test_mp4(ps, example_run, tmp_path, capsys) -> None:
    iio = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "m"
    rc, err = render(
        capsys,
        str(example_run),
        "-o",
        str(out),
        "--mp4",
        "--frames",
        "::2",
        "--size",
        "321x241",
        "-q",
    )
    assert rc == 0, err
    n, _ = iio.count_frames_and_secs(str(out / "animation.mp4"))
    assert n == 6


def test_baseline_side_by_side_and_sheet(ps, disk_run, tmp_path, capsys) -> None:
    inp = load_run(disk_run, baseline=True)
    cam_path, cam = oblique_camera(tmp_path, inp.mesh.V)
    out = tmp_path / "pics"
    rc, err = render(
        capsys,
        str(disk_run),
        "-o",
        str(out),
        "--baseline",
        "--camera",
        str(cam_path),
        "--size",
        f"{W}x{H}",
        "--sheet",
        "3",
        "-q",
    )
    assert rc == 0, err
    r_px = sphere_pixels(disk_run, cam, inp.mesh.V)
    counts = []
    for k in range(inp.polar.n_frames):
        img = png(out / f"frame_{k:04d}.png")
        assert img.shape == (H, 2 * W, 3)
        left, right = img[:VIEW_H, :W], img[:VIEW_H, W:]
        sings, _ = inp.polar.singularities(inp.mesh, k)
        check_palette_pixels(left, cam, inp.mesh.V, inp.mesh.F, 4, sings, _loops(inp, k), r_px)
        bs, _ = inp.baseline.singularities(inp.mesh, k)
        counts.append(len(bs))
        check_palette_pixels(
            right, cam, inp.mesh.V, inp.mesh.F, 4, bs, _loops(inp, k, inp.baseline), r_px
        )
    # the baseline drawn is the report's: same singularity counts per frame
    report = json.loads((disk_run / "report.json").read_text())
    assert counts == report["baseline"][0]["n_singularities"]
    sheet = png(out / "sheet.png")
    assert sheet.shape[1] > 2.5 * sheet.shape[0] / 2  # three panels wide, two rows high


def test_baseline_npz_is_the_linear_baseline(disk_run) -> None:
    from polarinterp.field import NRoSyField

    f, b = np.load(disk_run / "field.npz"), np.load(disk_run / "baseline.npz")
    assert set(b.files) == set(f.files)
    for key in f.files:
        assert b[key].shape == f[key].shape and b[key].dtype == f[key].dtype, key
    inp = load_run(disk_run)
    mesh, N = inp.mesh, int(f["N"])

    def power(vec, mag):
        field = NRoSyField.from_vectors(mesh, N, vec)
        return NRoSyField(N, field.angles, mag).power()

    w0 = power(f["vectors"][0], f["magnitudes"][0])
    w1 = power(f["vectors"][-1], f["magnitudes"][-1])
    for k, t in enumerate(f["times"]):
        expect = (1 - t) * w0 + t * w1
        got = power(b["vectors"][k], b["magnitudes"][k])
        assert np.allclose(got, expect, atol=1e-8), k


def test_trajectories_drawn_only_when_asked(ps, example_run, tmp_path, capsys) -> None:
    colour = np.asarray(palette.trajectory_color(Fraction(1, 4)), dtype=np.uint8)
    found = []
    for flag in ((), ("--trajectories",)):
        out = tmp_path / f"t{len(flag)}"
        rc, err = render(
            capsys,
            str(example_run),
            "-o",
            str(out),
            "--frames",
            "5",
            "--size",
            f"{W}x{H}",
            "-q",
            *flag,
        )
        assert rc == 0, err
        view = png(out / "frame_0005.png")[:VIEW_H]
        found.append(int(np.count_nonzero(np.all(view == colour, axis=2))))
    assert found[0] == 0 and found[1] > 50


def test_single_field(ps, tmp_path, capsys) -> None:
    field = tmp_path / "f.npz"
    argv = ["design", "icosphere:3", "--N", "4", "-o", str(field), "--quiet"]
    for v in (0, 50, 100, 150, 200, 300, 400, 500):
        argv += ["--singularity", f"{v}:1"]
    assert main(argv) == 0
    rc, err = render(
        capsys, "icosphere:3", str(field), "--size", f"{W}x{H}", "--camera", "front", "-q"
    )
    assert rc == 0, err
    img = png(tmp_path / "f.png")
    assert img.shape == (H, W, 3)
    from polarinterp.render.inputs import load_single
    from polarinterp.render.pictures import Renderer, RenderOptions

    inp = load_single("icosphere:3", field)
    sings, _ = inp.polar.singularities(inp.mesh, 0)
    assert sorted(sings) == [0, 50, 100, 150, 200, 300, 400, 500]
    r = Renderer(inp, RenderOptions(size=(W, H), camera="front"), [0])
    cam, radius = r.camera, r.scene.sphere_radius
    r.close()
    r_px = radius / np.array([cam.pixel_size(d, VIEW_H) for d in cam.depth(inp.mesh.V)])
    assert check_palette_pixels(img[:VIEW_H], cam, inp.mesh.V, inp.mesh.F, 4, sings, {}, r_px)


def test_one_field_of_a_run_says_which_frame_it_draws(ps, example_run, tmp_path, capsys):
    from polarinterp.render.inputs import load_single

    out = tmp_path / "last.png"
    rc, err = render(capsys, "icosphere:2", str(example_run / "field.npz"), "-o", str(out),
                     "--size", f"{W}x{H}")  # fmt: skip
    assert rc == 0, err
    assert f"wrote {out} (frame 10 of 11, the last)" in err
    assert load_single("icosphere:2", example_run / "field.npz").polar.label == (
        "field.npz, frame 10 of 11")  # the caption's first words


def test_one_field_of_a_run_at_a_chosen_frame(ps, example_run, tmp_path, capsys):
    from polarinterp.render.inputs import load_single

    out = tmp_path / "third.png"
    rc, err = render(capsys, "icosphere:2", str(example_run / "field.npz"), "-o", str(out),
                     "--frame", "3", "--size", f"{W}x{H}")  # fmt: skip
    assert rc == 0, err
    assert f"wrote {out} (frame 3 of 11)\n" in err
    inp = load_single("icosphere:2", example_run / "field.npz", frame=-8)  # the same frame
    assert inp.polar.label == "field.npz, frame 3 of 11"
    run = json.loads((example_run / "singularities.json").read_text())
    # the drawn singularities are frame 3's (principal matching), not the last frame's
    got = sorted(inp.polar.singularities(inp.mesh, 0)[0])
    last = sorted(load_single("icosphere:2", example_run / "field.npz").polar.singularities(
        inp.mesh, 0)[0])  # fmt: skip
    assert got != last
    assert got == sorted(s["vertex"] for s in run["frames"][3]["singularities"])


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["RUN", "--frame", "3"], "--frame K is for MESH FIELD; a run directory takes --frames K"),
        (["icosphere:2", "RUN/field.npz", "--frame", "11"], "frame 11 out of range (11 frames)"),
        (["icosphere:2", "RUN/field.npz", "--frame", "1.5"], "--frame"),
    ],
)
def test_frame_option_errors(example_run, tmp_path, capsys, argv, needle) -> None:
    argv = [a.replace("RUN", str(example_run)) for a in argv]
    rc, err = render(capsys, *argv, "-o", str(tmp_path / "x.png"))
    assert rc == 2
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()


def test_plots_without_frames_need_no_renderer(example_run, tmp_path, capsys) -> None:
    out = tmp_path / "p"
    rc, err = render(capsys, str(example_run), "-o", str(out), "--plots", "--frames", "none")
    assert rc == 0, err
    assert sorted(p.name for p in (out / "plots").iterdir()) == [
        "angle_change.png",
        "singularities.png",
        "timings.png",
    ]
    assert not list(out.glob("frame_*.png"))
    # a report without the baseline: the plots say so in one line each
    run = tmp_path / "nobase"
    shutil.copytree(example_run, run)
    rep = json.loads((run / "report.json").read_text())
    rep["baseline"] = None
    (run / "report.json").write_text(json.dumps(rep))
    rc, err = render(capsys, str(run), "--plots", "--frames", "none", "-q")
    assert rc == 0
    notes = [ln for ln in err.splitlines() if ln.startswith("polarinterp: note:")]
    assert len(notes) == 2 and all("baseline" in ln for ln in notes)
    assert (run / "render" / "plots" / "singularities.png").is_file()


# -- the viewer (its state and panel, under EGL) ---------------------------------------------
def test_viewer_panel_state_and_saved_camera(ps, disk_run, tmp_path, capsys) -> None:
    from polarinterp.render.viewer import Viewer

    inp = load_run(disk_run, baseline=True)
    v = Viewer(inp, ps, camera="top", camera_path=str(tmp_path / "cam.json"))
    ps.set_user_callback(v.gui)
    try:
        v.playing, v.fps = True, 1e6
        for _ in range(3):
            ps.frame_tick()
        assert v.frame == 3  # played three frames
        v.playing = False
        v.set_frame(99)
        assert v.frame == inp.polar.n_frames - 1
        v.toggle("singularities", False)
        assert not ps.get_point_cloud("singularities").is_enabled()
        v.toggle("singularities", True)
        v.toggle("trajectories", True)
        assert ps.get_curve_network("trajectories polar").is_enabled()
        v.which = 1
        v.refresh()
        assert not ps.get_curve_network("trajectories polar").is_enabled()
        assert ps.get_curve_network("trajectories linear baseline").is_enabled()
        ps.frame_tick()
        view = ps.get_camera_view_matrix()
        path = v.save_camera()
    finally:
        ps.clear_user_callback()
    saved = load_camera(path)
    assert np.allclose(saved.view_matrix(), view, atol=1e-5)
    # render --camera reproduces the viewer's view
    rc, err = render(
        capsys,
        str(disk_run),
        "-o",
        str(tmp_path / "r"),
        "--camera",
        str(path),
        "--frames",
        "0",
        "--size",
        f"{W}x{H}",
        "-q",
    )
    assert rc == 0, err
    assert np.allclose(ps.get_camera_view_matrix(), view, atol=1e-5)


def test_view_command_wiring(ps, disk_run, tmp_path, monkeypatch) -> None:
    """``polarinterp view`` end to end, with the window replaced by the offscreen backend."""
    import polarinterp.render.backend as backend

    ticks = []

    def show(*_: object) -> None:  # what the window's event loop does, three frames
        for _ in range(3):
            ps.frame_tick()
            ticks.append(1)

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(backend, "polyscope_window", lambda: ps)
    monkeypatch.setattr(ps, "show", show)
    (disk_run / "baseline.npz").stat()  # the viewer offers the baseline when it is there
    assert main(["view", str(disk_run), "--save-camera", str(tmp_path / "c.json")]) == 0
    assert len(ticks) == 3
    field = tmp_path / "f.npz"
    assert (
        main(["design", "icosphere:2", "--N", "2", "--smoothest", "-o", str(field), "--quiet"]) == 0
    )
    assert main(["view", "icosphere:2", str(field)]) == 0  # one field: no slider
    assert len(ticks) == 6
    assert main(["view", "icosphere:2", str(field), "--frame", "0"]) == 0  # its only frame
    assert len(ticks) == 9


def test_the_docs_quick_start_runs_in_order(ps, tmp_path, monkeypatch) -> None:
    """docs/render.md's first block, line by line in one directory (not the install line
    nor the interactive viewer): each command succeeds where the one before left off."""
    import shlex

    text = (Path(__file__).resolve().parents[1] / "docs" / "render.md").read_text()
    block = text.split("```bash\n", 1)[1].split("```", 1)[0]
    commands = [shlex.split(ln, comments=True) for ln in block.splitlines()]
    commands = [c for c in commands if c and c[0] == "polarinterp" and c[1] != "view"]
    assert len(commands) >= 4
    monkeypatch.chdir(tmp_path)
    for argv in commands:
        assert main([*argv[1:], "--quiet"]) == 0, shlex.join(argv)
    assert (tmp_path / "out" / "render").is_dir() and (tmp_path / "key.png").is_file()
