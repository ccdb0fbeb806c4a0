"""``polarinterp run``: the output contract (docs/run.md), errors, ``--rawfield``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from polarinterp.cli import main
from polarinterp.config import resolve
from polarinterp.field import NRoSyField, field_indices
from polarinterp.io.fields import save_field
from polarinterp.io.rawfield import read_rawfield
from polarinterp.mesh import TriMesh
from polarinterp.registry import get_plugin_manager
from polarinterp.run.example import EXAMPLE_YAML, example_config
from polarinterp.run.keyframes import load_keyframe
from polarinterp.stages import STAGE_INTERFACES

REPO = Path(__file__).resolve().parents[1]
NPZ_KEYS = {"V", "F", "N", "times", "vectors", "magnitudes"}


@pytest.fixture(scope="module")
def example_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "out"
    assert main(["run", "--example", "-o", str(out), "--quiet", "--rawfield"]) == 0
    return out


@pytest.fixture(scope="module")
def example_keyframes():
    pm = get_plugin_manager(autoload=False)
    resolved = resolve(example_config(), pm)
    mesh = TriMesh.builtin("icosphere:2")
    return mesh, [
        load_keyframe(mesh, k, resolved.N, resolved.seed, "k") for k in resolved.keyframes
    ]


def test_output_files_are_exactly_the_contract(example_out: Path) -> None:
    assert sorted(p.name for p in example_out.iterdir()) == [
        ".polarinterp",  # the marker --overwrite looks for
        "field.npz",
        "frames",
        "report.json",
        "singularities.json",
    ]
    frames = sorted(p.name for p in (example_out / "frames").iterdir())
    assert frames == [f"frame_{k:04d}.rawfield" for k in range(11)]
    leftovers = [p.name for p in example_out.parent.iterdir() if p.name != "out"]
    assert leftovers == []  # the temporary directory was renamed, nothing else is left


def test_field_npz_keys_shapes_dtypes(example_out: Path) -> None:
    with np.load(example_out / "field.npz") as d:
        z = {k: d[k] for k in d.files}
    assert set(z) == NPZ_KEYS
    V, F = z["V"], z["F"]
    assert V.dtype == np.float64 and V.ndim == 2 and V.shape[1] == 3
    assert F.dtype == np.int64 and F.shape[1] == 3
    assert z["N"].shape == () and np.issubdtype(z["N"].dtype, np.integer) and int(z["N"]) == 4
    assert z["times"].dtype == np.float64 and z["times"].shape == (11,)
    assert np.allclose(z["times"], np.arange(11) / 10)
    assert z["vectors"].dtype == np.float64 and z["vectors"].shape == (11, F.shape[0], 3)
    assert z["magnitudes"].dtype == np.float64 and z["magnitudes"].shape == (11, F.shape[0])
    mesh = TriMesh(V, F)
    assert np.allclose(np.linalg.norm(z["vectors"], axis=2), 1.0, atol=1e-12)  # unit
    normal = np.einsum("kfi,fi->kf", z["vectors"], mesh.face_normals)
    assert np.abs(normal).max() < 1e-12  # tangent
    assert np.allclose(z["magnitudes"], 1.0)  # unit keyframes stay unit


def test_recomputed_singularities_equal_the_json_in_every_frame(example_out: Path) -> None:
    sings = json.loads((example_out / "singularities.json").read_text())
    assert set(sings) == {"N", "frames", "matching"} and sings["N"] == 4
    with np.load(example_out / "field.npz") as d:
        mesh = TriMesh(d["V"], d["F"])
        vectors, times = d["vectors"], d["times"]
    assert len(sings["frames"]) == vectors.shape[0]
    for k, fr in enumerate(sings["frames"]):
        assert set(fr) == {"t", "singularities", "boundary_indices", "generator_indices"}
        assert fr["t"] == pytest.approx(times[k])
        _, idx = field_indices(mesh, NRoSyField.from_vectors(mesh, 4, vectors[k]))
        assert fr["singularities"] == idx.singularities(), k
        assert fr["boundary_indices"] == [int(x) for x in idx.boundary]
        assert fr["generator_indices"] == [int(x) for x in idx.generator]
        assert sum(s["index"] for s in fr["singularities"]) == 4 * mesh.chi
    assert sings["matching"], "the example moves singularities"
    for m in sings["matching"]:
        assert set(m) == {"from", "to", "amount"}
        assert isinstance(m["amount"], int) and m["amount"] != 0
        for end in (m["from"], m["to"]):
            assert len(end) == 1 and next(iter(end)) in ("vertex", "loop")


def test_end_frames_equal_the_keyframes(example_out: Path, example_keyframes) -> None:
    mesh, keys = example_keyframes
    with np.load(example_out / "field.npz") as d:
        vectors = d["vectors"]
    for k, key in ((0, keys[0]), (-1, keys[1])):
        got = NRoSyField.from_vectors(mesh, 4, vectors[k])
        assert got.angle_error(key).max() < 1e-6


def test_report_has_times_statuses_metrics_and_baseline(example_out: Path) -> None:
    rep = json.loads((example_out / "report.json").read_text())
    for key in ("config", "plugins", "timings", "statuses", "metrics", "baseline", "comparison"):
        assert key in rep
    assert rep["config"]["stages"]["matcher"]["name"] == "lp"
    stages = rep["timings"]["stages"]
    assert set(stages) == set(STAGE_INTERFACES)
    assert all(v["seconds"] >= 0 and v["calls"] >= 1 for v in stages.values())
    assert stages["preprocessor"]["calls"] == 2
    for kind, s in rep["plugins"]["stages"].items():
        assert s["provider"]["distribution"] == "polarinterp" and s["provider"]["version"], kind
    assert rep["plugins"]["backends"]["lp"]["name"] == "highs-lp"
    st = rep["statuses"][0]
    assert st["matcher"]["status"] == "optimal" and st["matcher"]["integral"] is True
    assert st["synchronizer"]["status"] == "optimal"
    assert st["boundary_optimizer"]["status"] == "optimal"
    m = rep["metrics"]
    assert m["singularities_match"] and m["index_theorem"] and m["mismatched_frames"] == []
    assert m["keyframe_error"] < 1e-6 and m["reproduction_error"] < 1e-6
    assert {"mean_angle_change", "max_angle_change"} <= set(m)
    base = rep["baseline"]
    assert len(base) == 1 and {
        "mean_angle_change",
        "max_angle_change",
        "n_singularities",
        "topology_changes",
    } <= set(base[0])
    assert rep["comparison"]["mean_angle_change"]["linear"] == base[0]["mean_angle_change"]


def test_rawfield_frames_are_readable(example_out: Path) -> None:
    with np.load(example_out / "field.npz") as d:
        mesh = TriMesh(d["V"], d["F"])
        vectors = d["vectors"]
    for k in (0, 5, 10):
        rf = read_rawfield(
            example_out / "frames" / f"frame_{k:04d}.rawfield",
            normals=mesh.face_normals,
            n_faces=mesh.n_faces,
        )
        assert rf.N == 4
        assert np.allclose(rf.vectors[:, 0, :], vectors[k], atol=1e-12)


def test_builtin_example_is_configs_example() -> None:
    pm = get_plugin_manager(autoload=False)
    from polarinterp.config import load_config

    shipped = resolve(load_config(REPO / "configs" / "example.yaml"), pm)
    assert resolve(example_config(), pm).fingerprint() == shipped.fingerprint()
    assert yaml.safe_load(EXAMPLE_YAML)["mesh"] == "icosphere:2"


# -- failures: one line on stderr, exit 2, no OUTDIR ---------------------------------------
def _fails(capsys, tmp_path: Path, argv: list[str], needle: str) -> None:
    out = tmp_path / "out"
    assert main([*argv, "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("polarinterp: error: "), err
    assert needle in err, err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out")] == []


def _write(tmp_path: Path, data: dict) -> str:
    path = tmp_path / "cfg" / "run.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_mismatched_N_keyframe_fails_cleanly(capsys, tmp_path: Path) -> None:
    mesh = TriMesh.builtin("icosphere:2")
    (tmp_path / "cfg").mkdir()
    save_field(mesh, NRoSyField.unit(1, np.zeros(mesh.n_faces)), tmp_path / "cfg" / "one.npz")
    cfg = _write(
        tmp_path,
        {
            "mesh": "icosphere:2",
            "N": 4,
            "frames": 4,
            "keyframes": [{"npz": "one.npz"}, {"design": {"method": "smoothest"}}],
        },
    )
    _fails(capsys, tmp_path, ["run", cfg], "N=1")


def test_missing_keyframe_file_fails_cleanly(capsys, tmp_path: Path) -> None:
    cfg = _write(
        tmp_path,
        {
            "mesh": "icosphere:2",
            "N": 1,
            "frames": 4,
            "keyframes": [{"rawfield": "nope.rawfield"}, {"rawfield": "nope2.rawfield"}],
        },
    )
    _fails(capsys, tmp_path, ["run", cfg], "file not found")


def test_bad_config_path_and_bad_mesh_fail_cleanly(capsys, tmp_path: Path) -> None:
    _fails(capsys, tmp_path, ["run", str(tmp_path / "missing.yaml")], "config file not found")
    cfg = _write(
        tmp_path,
        {
            "mesh": "icosfere",
            "N": 1,
            "frames": 4,
            "keyframes": [{"design": {"method": "smoothest"}}, {"design": {"method": "smoothest"}}],
        },
    )
    _fails(capsys, tmp_path, ["run", cfg], "did you mean 'icosphere'")


def test_vertex_out_of_range_fails_cleanly(capsys, tmp_path: Path) -> None:
    cfg = _write(
        tmp_path,
        {
            "mesh": "icosphere:1",
            "N": 1,
            "frames": 4,
            "keyframes": [
                {
                    "design": {
                        "method": "prescribed",
                        "singularities": [{"vertex": 10**6, "index": 2}],
                    }
                },
                {"design": {"method": "smoothest"}},
            ],
        },
    )
    _fails(capsys, tmp_path, ["run", cfg], "out of range")


def test_config_xor_example(capsys, tmp_path: Path) -> None:
    _fails(capsys, tmp_path, ["run"], "CONFIG or --example")


def test_existing_outdir_needs_overwrite(capsys, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["run", "--example", "-o", str(out), "--quiet"]) == 0
    (out / "notes.txt").write_text("x")  # a run's output directory, with a file added
    assert main(["run", "--example", "-o", str(out), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (out / "notes.txt").exists()
    assert main(["run", "--example", "-o", str(out), "--quiet", "--overwrite"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        ".polarinterp",
        "field.npz",
        "report.json",
        "singularities.json",
    ]


def test_overwrite_replaces_only_what_a_command_wrote(capsys, tmp_path: Path, monkeypatch) -> None:
    """--overwrite never deletes a directory polarinterp did not write, the current
    directory, the command's own inputs, or the target of a symbolic link."""
    import json

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    assert main(["run", "--example", "-o", str(mine), "--quiet", "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert err == (f"polarinterp: error: {mine}: --overwrite replaces only a directory a "
                   "polarinterp command wrote (it has no .polarinterp file; it holds thesis.tex); "
                   "remove it yourself or choose another output directory\n")  # fmt: skip
    assert (mine / "thesis.tex").read_text() == "precious"
    # the run's own config inside the directory it would replace
    work = tmp_path / "work"
    assert main(["run", "--example", "-o", str(work), "--quiet"]) == 0
    cfg = _write(work, yaml.safe_load(EXAMPLE_YAML))
    assert main(["run", cfg, "-o", str(work), "--quiet", "--overwrite"]) == 2
    assert f"would delete this command's input {cfg}" in capsys.readouterr().err
    assert Path(cfg).is_file()
    # the current directory (-o . or a parent of it)
    monkeypatch.chdir(work)
    for target in (".", str(work)):
        assert main(["run", "--example", "-o", target, "--quiet", "--overwrite"]) == 2
        assert "is the current directory or holds it" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    # a symbolic link: refused before any work, nothing written
    link = tmp_path / "link"
    link.symlink_to(work)
    for extra in ([], ["--overwrite"]):
        assert main(["run", "--example", "-o", str(link), "--quiet", *extra]) == 2
        assert "is a symbolic link" in capsys.readouterr().err
        assert link.is_symlink() and Path(cfg).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "mine", "work"]  # no debris
    marker = json.loads((work / ".polarinterp").read_text())
    assert marker["command"] == "run"


def test_output_rawfield_from_the_config(tmp_path: Path) -> None:
    data = yaml.safe_load(EXAMPLE_YAML)
    data.update(frames=2, output={"rawfield": True, "baseline": False})
    cfg = _write(tmp_path, data)
    out = tmp_path / "out"
    assert main(["run", cfg, "-o", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in (out / "frames").iterdir()) == [
        "frame_0000.rawfield",
        "frame_0001.rawfield",
        "frame_0002.rawfield",
    ]
    rep = json.loads((out / "report.json").read_text())
    assert rep["baseline"] is None and rep["frames"] == 2


def test_a_closed_pipe_on_stdout_ends_quietly() -> None:
    """``polarinterp schema --plugins | head -c 10``: the reader is gone before the
    output is written; the command stops with SIGPIPE's status and prints nothing."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-c", "from polarinterp.cli import main; raise SystemExit(main())",
         "schema", "--plugins"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    proc.stdout.close()  # the reader goes away at once
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(60) == 141, err
    assert err == ""


def test_a_command_without_standard_output_still_succeeds(tmp_path) -> None:
    """Started with stdout closed (``>&-``, pythonw: ``sys.stdout is None``)."""
    import subprocess
    import sys

    code = ("import sys; sys.stdout = None\n"
            "from polarinterp.cli import main\n"
            "raise SystemExit(main())")  # fmt: skip
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", code, "run", "--example", "-o", str(out), "-q"],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and (out / "field.npz").is_file()
    # commands that write their result to standard output: discarded, as print does
    for words in (["schema", "--plugins"], ["plugins", "--json"], ["validate", "--json",
                                                                   "configs/fast.yaml"]):
        proc = subprocess.run([sys.executable, "-c", code, *words], capture_output=True,
                              text=True, timeout=300, cwd=REPO)  # fmt: skip
        assert proc.returncode == 0, (words, proc.stderr)
        assert proc.stderr == "" and proc.stdout == "", words


def test_overwrite_replaces_an_output_written_before_the_marker(capsys, tmp_path: Path) -> None:
    """A run directory of an earlier version (no .polarinterp, only a run's files) is still
    replaced; one more foreign file and it is not."""
    out = tmp_path / "old"
    assert main(["run", "--example", "-o", str(out), "--quiet"]) == 0
    (out / ".polarinterp").unlink()
    assert main(["run", "--example", "-o", str(out), "--quiet", "--overwrite"]) == 0
    (out / ".polarinterp").unlink()
    (out / "notes.txt").write_text("mine")
    assert main(["run", "--example", "-o", str(out), "--quiet", "--overwrite"]) == 2
    assert "it has no .polarinterp file; it holds field.npz, notes.txt" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"
