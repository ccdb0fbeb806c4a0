"""``polarinterp render`` / ``view`` error paths: one line, exit 2, nothing written."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from polarinterp.cli import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "out"
    assert main(["run", "--example", "-o", str(out), "-q"]) == 0
    return out


def fails(capsys, argv: list[str], *, match: str, nothing_in: Path | None = None) -> str:
    """``argv`` exits 2 with one line naming ``match``; ``nothing_in`` gets no new file."""
    before = sorted(p.name for p in nothing_in.iterdir()) if nothing_in else None
    rc = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("polarinterp: error: "), err
    assert match in lines[0], lines[0]
    if nothing_in is not None:
        assert sorted(p.name for p in nothing_in.iterdir()) == before
    return lines[0]


def copy_run(run_dir: Path, tmp_path: Path) -> Path:
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    return d


def test_bad_outdir(capsys, tmp_path) -> None:
    fails(capsys, ["render", str(tmp_path / "nope")], match="does not exist", nothing_in=tmp_path)
    (tmp_path / "afile").write_text("x")
    fails(capsys, ["render", str(tmp_path / "afile")], match="not a directory", nothing_in=tmp_path)
    (tmp_path / "empty").mkdir()
    fails(
        capsys,
        ["render", str(tmp_path / "empty")],
        match="field.npz",
        nothing_in=tmp_path / "empty",
    )


@pytest.mark.parametrize("missing", ["field.npz", "singularities.json"])
def test_missing_files(capsys, run_dir, tmp_path, missing) -> None:
    d = copy_run(run_dir, tmp_path)
    (d / missing).unlink()
    fails(capsys, ["render", str(d)], match=missing, nothing_in=d)


def test_n_mismatch_and_inconsistent_files(capsys, run_dir, tmp_path) -> None:
    d = copy_run(run_dir, tmp_path)
    sj = json.loads((d / "singularities.json").read_text())
    (d / "singularities.json").write_text(json.dumps(dict(sj, N=2)))
    fails(capsys, ["render", str(d)], match="N mismatch", nothing_in=d)
    (d / "singularities.json").write_text(json.dumps(dict(sj, frames=sj["frames"][:-1])))
    fails(capsys, ["render", str(d)], match="frames", nothing_in=d)
    bad = json.loads(json.dumps(sj))
    bad["frames"][3]["singularities"][0]["vertex"] = 10**6
    (d / "singularities.json").write_text(json.dumps(bad))
    fails(capsys, ["render", str(d)], match="frames[3].singularities[0]", nothing_in=d)
    (d / "singularities.json").write_text(json.dumps(sj))
    rep = json.loads((d / "report.json").read_text())
    (d / "report.json").write_text(json.dumps(dict(rep, N=3)))
    fails(capsys, ["render", str(d)], match="N mismatch", nothing_in=d)
    (d / "report.json").write_text(json.dumps(rep))
    a = dict(np.load(d / "field.npz"))
    np.savez(d / "field.npz", **dict(a, vectors=a["vectors"][:, :-1]))
    fails(capsys, ["render", str(d)], match="'vectors'", nothing_in=d)
    (d / "field.npz").write_text("not a zip")
    fails(capsys, ["render", str(d)], match="cannot read", nothing_in=d)


@pytest.mark.parametrize(
    ("flag", "value", "match"),
    [
        ("--frames", "99", "--frames"),
        ("--frames", "::0", "--frames"),
        ("--frames", "x", "--frames"),
        ("--size", "12x12", "--size"),
        ("--size", "big", "--size"),
        ("--glyphs", "lots", "--glyphs"),
        ("--camera", "sideways", "--camera"),
        ("--camera", "missing.json", "missing.json"),
        ("--fps", "0", "--fps"),
        ("--fps", "0.001", "--fps must be between 0.01 and 1000, got 0.001"),
        ("--fps", "inf", "--fps must be between"),
        ("--ssaa", "5", "--ssaa"),
        ("--sheet", "0", "--sheet: the number of frames must be >= 1, got 0"),
        ("--frames", "1" + "0" * 5000, "--frames: cannot read '1000"),
        ("--size", "\uff10\uff11\uff10\uff10x100", "--size"),  # full-width digits
        ("--ssaa", "1_0", "is not an integer"),
        ("--size", "8192x8192", "--size 8192x8192 with --ssaa 2 renders 16384x16384 pixels; at "
         "most 8192 per side"),
    ],
)
def test_bad_options(capsys, run_dir, flag, value, match) -> None:
    fails(capsys, ["render", str(run_dir), flag, value], match=match, nothing_in=run_dir)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"N": np.int64(100000)}, "key 'N' must be one integer in [1, 64]"),  # segfaulted
        ({"times": "reversed"}, "key 'times' must increase"),
        ({"magnitudes": "negated"}, "key 'magnitudes' is negative at frame 0, face 0"),
        ({"vectors": "complex"}, "key 'vectors' has dtype complex128, expected real floating"),
    ],
)
def test_field_npz_is_checked_as_a_field(capsys, run_dir, tmp_path, change, match) -> None:
    d = copy_run(run_dir, tmp_path)
    a = dict(np.load(d / "field.npz"))
    for key, value in change.items():
        if isinstance(value, str):
            value = {"reversed": lambda x: x[::-1], "negated": lambda x: -x - 1.0,
                     "complex": lambda x: x + 0j}[value](a[key])  # fmt: skip
        a[key] = value
    np.savez(d / "field.npz", **a)
    fails(capsys, ["render", str(d)], match=match, nothing_in=d)


def test_deeply_nested_json_is_one_line(capsys, run_dir, tmp_path) -> None:
    deep = "[" * 100_000 + "]" * 100_000
    cam = tmp_path / "deep.json"
    cam.write_text(deep)
    fails(capsys, ["render", str(run_dir), "--camera", str(cam)], match="nested too deeply")
    d = copy_run(run_dir, tmp_path)
    (d / "singularities.json").write_text(deep)
    fails(capsys, ["render", str(d)], match="singularities.json: JSON nested too deeply",
          nothing_in=d)  # fmt: skip


def test_baseline_needs_baseline_npz(capsys, run_dir) -> None:
    line = fails(
        capsys, ["render", str(run_dir), "--baseline"], match="baseline.npz", nothing_in=run_dir
    )
    assert "baseline_frames" in line


def test_nothing_to_render_and_flags_of_the_wrong_mode(capsys, run_dir, tmp_path) -> None:
    fails(capsys, ["render", str(run_dir), "--frames", "none"], match="--plots", nothing_in=run_dir)
    fails(
        capsys,
        ["render", str(run_dir), "--frames", "none", "--plots", "--gif"],
        match="--gif",
        nothing_in=run_dir,
    )
    fails(
        capsys,
        ["render", "icosphere:2", str(run_dir / "field.npz"), "--gif"],
        match="run output directory",
        nothing_in=run_dir,
    )
    fails(capsys, ["render", "a", "b", "c"], match="OUTDIR", nothing_in=run_dir)


def test_existing_output_is_refused(capsys, run_dir, tmp_path) -> None:
    out = tmp_path / "pics"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    fails(
        capsys,
        ["render", str(run_dir), "-o", str(out), "--frames", "none", "--plots"],
        match="not empty",
        nothing_in=out,
    )


def test_overwrite_never_deletes_the_run_it_renders(capsys, run_dir, tmp_path) -> None:
    run = copy_run(run_dir, tmp_path)
    before = sorted(p.name for p in run.iterdir())
    for out in (run, run.parent):  # the run itself, or a directory holding it
        fails(capsys, ["render", str(run), "-o", str(out), "--overwrite", "--frames", "none",
                       "--plots"], match="would delete this command's input")  # fmt: skip
    assert sorted(p.name for p in run.iterdir()) == before


def test_a_camera_file_is_read_only_when_it_is_a_small_regular_file(capsys, run_dir,
                                                                    tmp_path) -> None:  # fmt: skip
    fifo = tmp_path / "cam.json"
    os.mkfifo(fifo)
    for cam, what in (("/dev/zero", "a character device"), (str(fifo), "a FIFO (named pipe)"),
                      (str(tmp_path), "a directory")):  # fmt: skip
        fails(capsys, ["render", str(run_dir), "-o", str(tmp_path / "pics"), "--camera", cam],
              match=f"{cam}: {what}, not a regular file")  # fmt: skip
    assert not (tmp_path / "pics").exists()


def test_the_picture_of_one_field_needs_overwrite_to_replace(capsys, run_dir, tmp_path) -> None:
    png = tmp_path / "one.png"
    png.write_bytes(b"old")
    fails(capsys, ["render", "icosphere:3", str(run_dir / "field.npz"), "-o", str(png)],
          match=f"{png}: file exists (use --overwrite to replace it)")  # fmt: skip
    assert png.read_bytes() == b"old"


def test_mp4_without_imageio_ffmpeg(capsys, run_dir, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    fails(capsys, ["render", str(run_dir), "--mp4"], match="polarinterp[mp4]", nothing_in=run_dir)


def test_render_without_polyscope_names_the_extra(capsys, run_dir, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "polyscope", None)
    fails(capsys, ["render", str(run_dir)], match="polarinterp[render]", nothing_in=run_dir)


def test_render_without_pillow_names_the_extra(capsys, run_dir, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "PIL", None)
    line = fails(capsys, ["render", str(run_dir)], match="polarinterp[render]",
                 nothing_in=run_dir)  # fmt: skip
    assert "rendering needs Pillow" in line


def test_view_without_display(capsys, run_dir, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    line = fails(capsys, ["view", str(run_dir)], match="no display", nothing_in=run_dir)
    assert line == "polarinterp: error: no display — use polarinterp render"


def test_view_frame_is_for_one_field(capsys, run_dir) -> None:
    line = fails(capsys, ["view", str(run_dir), "--frame", "2"], match="--frame",
                 nothing_in=run_dir)  # fmt: skip
    assert line == (
        "polarinterp: error: --frame K is for MESH FIELD; a run directory has the time slider"
    )


def test_render_without_egl_says_what_to_install(run_dir, tmp_path) -> None:
    """A machine whose EGL has no driver (glvnd finds no vendor library): one line, exit 2."""
    pytest.importorskip("polyscope")
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES=str(tmp_path / "no-vendor.json"))
    out = tmp_path / "pics"
    proc = subprocess.run(
        [sys.executable, "-m", "polarinterp", "render", str(run_dir), "-o", str(out)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("polarinterp: error: "), proc.stderr
    assert "EGL" in lines[0] and "apt-get install libegl1" in lines[0]
    assert proc.stdout == ""
    assert not out.exists() and not list(tmp_path.glob(".pics*"))


def test_baseline_frames_config_key(tmp_path) -> None:
    """``output.baseline_frames: true`` writes baseline.npz; the default does not."""
    import yaml

    from polarinterp.run.example import EXAMPLE_YAML

    data = yaml.safe_load(EXAMPLE_YAML)
    data["frames"] = 2
    for flag in (False, True):
        data["output"] = {"baseline_frames": flag}
        cfg = tmp_path / f"c{flag}.yaml"
        cfg.write_text(yaml.safe_dump(data))
        out = tmp_path / f"o{flag}"
        assert main(["run", str(cfg), "-o", str(out), "-q"]) == 0
        assert (out / "baseline.npz").is_file() == flag
    b, f = np.load(out / "baseline.npz"), np.load(out / "field.npz")
    assert b["vectors"].shape == f["vectors"].shape and b["N"] == f["N"]


def test_a_report_of_another_mesh_is_refused(capsys, run_dir, tmp_path) -> None:
    run = copy_run(run_dir, tmp_path)
    rep = json.loads((run / "report.json").read_text())
    rep["mesh"]["n_faces"] += 960  # another run's report beside these frames
    (run / "report.json").write_text(json.dumps(rep))
    fails(capsys, ["render", str(run), "--frames", "none", "--plots"],
          match="report.json: its mesh has n_faces = ", nothing_in=run)  # fmt: skip



def test_a_sheet_larger_than_an_image_viewer_opens_is_refused(capsys, run_dir) -> None:
    """--sheet 200 of 1280x960 pictures made a 178392-pixel-wide PNG (1.75 GB while
    drawing); refused before anything is drawn, naming how many fit."""
    line = fails(capsys, ["render", str(run_dir), "--sheet", "200", "--size", "4000x3000"],
                 match="--sheet 200", nothing_in=run_dir)  # fmt: skip
    assert "at most 7 at this size" in line and "lower --sheet or --size" in line


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d["frames"][0]["singularities"][0].update(index=10**400), "|index| <= 2147483647"),
    (lambda d: d["frames"][0]["singularities"][0].update(vertex=10**400),
     "(an integer of about 401 digits) is not a mesh vertex"),
    (lambda d: d["frames"][0].update(t=10**400), "frames[0].t = (an integer of about 401"),
    (lambda d: d["frames"][0].update(boundary_indices=[2**70]), "must list 0 integers"),
])  # fmt: skip
def test_huge_numbers_in_singularities_json_are_one_line(capsys, run_dir, tmp_path, edit,
                                                         needle) -> None:  # fmt: skip
    """They overflowed numpy's arrays, float() or the palette: tracebacks, exit 1."""
    d = copy_run(run_dir, tmp_path)
    path = d / "singularities.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    fails(capsys, ["render", str(d), "-o", str(tmp_path / "r")], match=needle)


@pytest.mark.parametrize("edit, needle", [
    (lambda r: r["metrics"].update(per_step_mean=["a", None, {}]),
     "metrics.per_step_mean holds 'a'; expected finite numbers"),
    (lambda r: r["metrics"].update(per_step_mean=[0.1, 0.2, 0.3]),
     "metrics.per_step_mean has 3 entries for the run's 10"),
    (lambda r: r["timings"].update(setup=[1, 2]), "timings.setup must be an object"),
    (lambda r: r["timings"].update(stages={f"s{i}": {"seconds": 1.0} for i in range(20000)}),
     "timings.stages must be an object of at most 256 entries"),
    (lambda r: r["baseline"][0].update(n_singularities=[10**400] * 11),
     "baseline[0].n_singularities holds (an integer of about 401 digits)"),
])  # fmt: skip
def test_a_damaged_report_is_one_line_before_the_plots(capsys, run_dir, tmp_path, edit,
                                                       needle) -> None:  # fmt: skip
    """The plots read report.json: damaged entries were tracebacks from matplotlib and
    numpy, and 20000 stages ran past two minutes."""
    d = copy_run(run_dir, tmp_path)
    path = d / "report.json"
    rep = json.loads(path.read_text())
    edit(rep)
    path.write_text(json.dumps(rep))
    fails(capsys, ["render", str(d), "-o", str(tmp_path / "r"), "--plots", "--frames", "none"],
          match=needle)  # fmt: skip


@pytest.mark.parametrize("eye, needle", [
    ([0, 0, 1e40], "at most 1e+30 in absolute value"),
    ([0, 0, 10**400], "eye"),
])  # fmt: skip
def test_a_camera_beyond_the_gpus_float32_is_named(capsys, run_dir, tmp_path, eye,
                                                   needle) -> None:  # fmt: skip
    """An eye at 1e40 overflowed in the float32 cast ('floating-point failure', no file
    named); one of 401 digits was an OverflowError traceback."""
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"format": "polarinterp-camera", "version": 1, "eye": eye,
                               "target": [0, 0, 0],
                               "up": [0, 1, 0]}))
    line = fails(capsys, ["render", str(run_dir), "-o", str(tmp_path / "r"), "--camera", str(cam)],
                 match=needle)  # fmt: skip
    assert str(cam) in line
