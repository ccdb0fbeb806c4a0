"""``polarinterp analyze`` and ``polarinterp design``: the command-line contract."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import shared_file

from polarinterp.cli import main

ANALYZE_KEYS = {
    "N", "chi", "genus", "singularities", "boundary_indices", "generator_indices",
    "index_sum", "theorem_holds",
}  # fmt: skip


def run_json(capsys, *argv) -> dict:
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_analyze_says_which_frame_of_a_run_it_read(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--example", "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    field = str(out / "field.npz")
    last = run_json(capsys, "analyze", "icosphere:2", field, "--json")
    assert (last["frame"], last["frames"]) == (10, 11)
    first = run_json(capsys, "analyze", "icosphere:2", field, "--frame", "0", "--json")
    assert first["frame"] == 0 and first["singularities"] != last["singularities"]
    assert main(["analyze", "icosphere:2", field, "--frame", "-11"]) == 0
    assert capsys.readouterr().out.startswith(f"frame 0 of the 11 frames of {field}")
    assert main(["analyze", "icosphere:2", field, "--frame", "11"]) == 2
    assert "frame 11 out of range (11 frames)" in capsys.readouterr().err


def test_design_then_analyze_round_trip(tmp_path, capsys):
    out = tmp_path / "k.rawfield"
    argv = ["design", "icosphere:3", "--N", "4", "-o", str(out), "--quiet"]
    for v in (0, 50, 100, 150, 200, 300, 400, 500):
        argv += ["--singularity", f"{v}:1"]
    assert main(argv) == 0
    res = run_json(capsys, "analyze", "icosphere:3", str(out), "--json")
    assert ANALYZE_KEYS <= set(res)
    assert res["N"] == 4 and res["chi"] == 2 and res["genus"] == 0
    assert sorted(s["vertex"] for s in res["singularities"]) == [
        0,
        50,
        100,
        150,
        200,
        300,
        400,
        500,
    ]
    assert all(s["index"] == 1 for s in res["singularities"])
    assert res["index_sum"] == 8 and res["theorem_holds"] is True


def test_design_torus_generators_and_npz(tmp_path, capsys):
    out = tmp_path / "t.npz"
    assert (
        main(
            [
                "design",
                "torus",
                "--N",
                "2",
                "--singularity",
                "10:1",
                "--singularity",
                "600:-1",
                "--generator",
                "0:3",
                "--generator",
                "1:-1",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "wrote" in err
    res = run_json(capsys, "analyze", "torus", str(out), "--json")
    assert res["generator_indices"] == [3, -1]
    assert {(s["vertex"], s["index"]) for s in res["singularities"]} == {(10, 1), (600, -1)}


def test_design_annulus_reports_chosen_loop_indices(tmp_path, capsys):
    out = tmp_path / "a.rawfield"
    assert main(["design", "annulus", "--N", "4", "--singularity", "300:1", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "chosen boundary-loop indices" in err
    res = run_json(capsys, "analyze", "annulus", str(out), "--json")
    assert sum(res["boundary_indices"]) == -1 and res["theorem_holds"]


def test_design_smoothest_with_alignment(tmp_path, capsys):
    out = tmp_path / "s.rawfield"
    assert (
        main(
            [
                "design",
                "icosphere:3",
                "--N",
                "4",
                "--smoothest",
                "--align",
                "0:0.5",
                "--seed",
                "2",
                "-o",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    res = run_json(capsys, "analyze", "icosphere:3", str(out), "--json")
    assert res["theorem_holds"] and res["index_sum"] == 8


def test_analyze_real_field_text(capsys):
    assert main(["analyze", str(shared_file("bumpy.off")), str(shared_file("bumpy.rawfield"))]) == 0
    out = capsys.readouterr().out
    assert "8 singular interior vertices" in out and "index theorem holds" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["design", "icosphere:3", "--N", "4", "--singularity", "0:1", "-o", "x.rawfield"],
            "must sum to N·χ = 4·2 = 8",
        ),
        (
            ["design", "icosphere:3", "--N", "4", "--singularity", "zero:1", "-o", "x.rawfield"],
            "--singularity must look like ID:INDEX",
        ),
        (["design", "nosuchmesh", "--N", "4", "-o", "x.rawfield"], "unknown built-in mesh"),
        (["design", "missing.obj", "--N", "4", "-o", "x.rawfield"], "missing.obj"),
        (
            ["design", "icosphere:3", "--N", "0", "--smoothest", "-o", "x.rawfield"],
            "N must be an integer",
        ),
        (
            ["design", "icosphere:3", "--N", "4", "--smoothest", "-o", "x.txt"],
            "unsupported field format",
        ),
        (["analyze", "icosphere:3", "nothere.rawfield"], "nothere.rawfield"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not list(tmp_path.iterdir())  # no partial output


def test_wrong_mesh_for_field(tmp_path, capsys):
    out = tmp_path / "k.rawfield"
    assert (
        main(["design", "icosphere:2", "--N", "1", "--smoothest", "-o", str(out), "--quiet"]) == 0
    )
    assert main(["analyze", "icosphere:3", str(out)]) == 2
    assert "faces" in capsys.readouterr().err


def test_console_script_no_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "polarinterp", "analyze", "icosphere:3", str(tmp_path / "x.npz")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("polarinterp: error:") and "Traceback" not in proc.stderr


def _next_to_boundary(spec: str) -> int:
    from polarinterp.mesh import TriMesh

    m = TriMesh.load(spec)
    t = m.topology
    bnd = t.boundary_vertex_mask
    touch = t.edges[bnd[t.edges].any(axis=1)].reshape(-1)
    return int(min(v for v in touch if not bnd[v]))


def test_design_json_reports_the_correction(tmp_path, capsys):
    v = _next_to_boundary("disk:4")
    out = tmp_path / "d.rawfield"
    argv = ["design", "disk:4", "--N", "4", "--singularity", f"{v}:2", "-o", str(out), "--json"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    res = json.loads(cap.out)
    assert ANALYZE_KEYS <= set(res)
    assert res["singularities"] == [{"vertex": v, "index": 2}] and res["theorem_holds"]
    assert res["output"] == str(out) and res["method"] == "prescribed"
    assert res["chosen_boundary"] == [0]
    c = res["correction"]
    assert c["applied"] is True and c["faces"] > 0 and c["illegal_edges"] > 0
    assert 0 < c["max_angle"] < 1 and 0 < c["rms_angle"] <= c["max_angle"]
    assert c["max_rotation_before"] >= 1.0 > c["max_rotation_after"]
    assert c["margin"] == 0.05 and v in c["vertices"]
    assert f"correction: corrected {c['illegal_edges']} edge(s)" in cap.err
    # the written field carries what the JSON says
    again = run_json(capsys, "analyze", "disk:4", str(out), "--json")
    assert again["singularities"] == res["singularities"]
    assert again["boundary_indices"] == res["boundary_indices"]
    # without the correction the same design is refused, and nothing is written
    out2 = tmp_path / "e.rawfield"
    argv2 = ["design", "disk:4", "--N", "4", "--singularity", f"{v}:2", "-o", str(out2),
             "--no-legalize"]  # fmt: skip
    assert main(argv2) == 2
    err = capsys.readouterr().err
    assert err.startswith("polarinterp: error:") and "too coarse" in err
    assert err.count("\n") == 1 and not out2.exists()


def test_design_reports_when_no_correction_was_needed(tmp_path, capsys):
    out = tmp_path / "k.rawfield"
    argv = ["design", "icosphere:3", "--N", "4", "-o", str(out), "--json"]
    for v in (0, 50, 100, 150, 200, 300, 400, 500):
        argv += ["--singularity", f"{v}:1"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    c = json.loads(cap.out)["correction"]
    assert c["applied"] is False and c["faces"] == 0 and c["max_angle"] == 0.0
    assert "correction: no correction needed" in cap.err


def test_unrealisable_design_names_the_vertex(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = ["design", "icosphere:3", "--N", "4", "--singularity", "100:6",
            "--singularity", "400:2", "-o", "x.rawfield"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("polarinterp: error: vertex 100 (index +6/4, 6 edges)")
    assert "too coarse" in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--singularity", "0:8", "--margin", "1.5"], "--margin must be in (0, 1)"),
        (["--smoothest", "--margin", "0.1"], "--margin need --singularity mode"),
        (["--smoothest", "--no-legalize"], "--no-legalize and --margin need"),
    ],
)
def test_design_correction_options_are_checked(tmp_path, monkeypatch, capsys, extra, message):
    monkeypatch.chdir(tmp_path)
    assert main(["design", "icosphere:3", "--N", "4", *extra, "-o", "x.rawfield"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
