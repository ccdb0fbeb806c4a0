"""Study files: keys, expansion (product, zip, exclude, seeds), validation with key paths."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from study_helpers import TORUS_KEYS, base_config, write_study

from polarinterp.cli import main
from polarinterp.config import ConfigValidationError, load_config, resolve
from polarinterp.study import is_study_file, load_study
from polarinterp.study.keys import KeyPathError, check_key, parse_key, set_key


def test_keys_parse_check_and_set():
    assert parse_key("keyframes[1].design") == ("keyframes", 1, "design")
    assert parse_key("keyframes.1.design") == ("keyframes", 1, "design")
    assert check_key("stages.detail_interpolator.options.tol")[-1] == "tol"
    with pytest.raises(KeyPathError) as err:
        check_key("stages.matchr")
    assert "did you mean 'matcher'" in err.value.suggestion
    with pytest.raises(KeyPathError, match="is a value"):
        check_key("N.x")
    data = {"stages": {"matcher": "lp"}, "mesh": "icosphere:2"}
    set_key(data, parse_key("stages.matcher.options.zero_sites"), "never")
    set_key(data, parse_key("mesh.options"), {"subdivisions": 1})
    assert data["stages"]["matcher"] == {"name": "lp", "options": {"zero_sites": "never"}}
    assert data["mesh"] == {"name": "icosphere:2", "options": {"subdivisions": 1}}
    for huge in ("keyframes." + "9" * 5000 + ".design", "keyframes[" + "9" * 5000 + "].design"):
        with pytest.raises(KeyPathError, match=r"list index .* is out of range") as err:
            parse_key(huge)  # int() refused more than 4300 digits: a ValueError traceback
        assert len(str(err.value)) < 300


def test_product_zip_exclude_seeds(tmp_path):
    path = write_study(
        tmp_path,
        axes={
            "backends.poisson": ["scipy-direct", "cholespy"],
            "mesh": ["icosphere:1", "torus:12"],
            "keyframes": {"values": [base_config()["keyframes"], TORUS_KEYS],
                          "labels": ["sphere", "torus"]},
            "frames": [3, 4],
        },
        zip=[["mesh", "keyframes"]],
        exclude=[{"backends.poisson": "cholespy", "frames": 4}],
        seeds=2,
    )
    study = load_study(path)
    # 2 poisson × 2 (mesh, keyframes) × 2 frames × 2 seeds, minus cholespy × frames 4 (4)
    assert len(study.cells) == 12
    assert [a.key for a in study.axes][-1] == "seed"
    for c in study.cells:
        assert (c.values["mesh"], c.values["keyframes"]) in {
            ("icosphere:1", "sphere"), ("torus:12", "torus")}
        assert not (c.values["backends.poisson"] == "cholespy" and c.values["frames"] == 4)
        assert c.resolved.frames == c.values["frames"] and c.resolved.seed == c.values["seed"]
        assert c.resolved.backends["poisson"].name == c.values["backends.poisson"]
    assert len({c.fingerprint for c in study.cells}) == 12
    assert study.compare == ["backends.poisson"]
    assert study.reference["backends.poisson"] == "scipy-direct"
    assert is_study_file(path) and not is_study_file(Path("configs/example.yaml"))


def test_cell_reproduces_as_a_run_config(tmp_path):
    """A cell's config, written as YAML, resolves to the cell's fingerprint."""
    study = load_study(write_study(tmp_path, axes={"stages.matcher": ["lp", "flow"]}))
    c = study.cells[1]
    cfg = tmp_path / "cell.yaml"
    cfg.write_text(c.yaml())
    assert resolve(load_config(cfg)).fingerprint() == c.fingerprint
    assert c.resolved.stages["matcher"].name == "flow"


def test_paths_are_relative_to_their_own_file(tmp_path):
    """The base config's paths are relative to the base; axis values to the study."""
    from polarinterp.io.fields import save_field
    from polarinterp.mesh import TriMesh
    from polarinterp.run.keyframes import load_keyframe

    mesh = TriMesh.builtin("icosphere:1")
    spec = resolve(load_config_from(tmp_path, base_config())).keyframes[0]
    field = load_keyframe(mesh, spec, 4, 0, "k")
    (tmp_path / "configs" / "keys").mkdir(parents=True)
    (tmp_path / "studies").mkdir()
    save_field(mesh, field, tmp_path / "configs" / "keys" / "k0.npz")
    save_field(mesh, field, tmp_path / "studies" / "k1.npz")
    base = base_config(keyframes=[{"npz": "keys/k0.npz"}, base_config()["keyframes"][1]])
    (tmp_path / "configs" / "base.yaml").write_text(yaml.safe_dump(base))
    path = write_study(tmp_path / "studies", base="../configs/base.yaml",
                       axes={"keyframes[1]": [{"npz": "k1.npz"}]})
    study = load_study(path)
    keys = study.cells[0].resolved.keyframes
    assert keys[0].npz == str((tmp_path / "configs" / "keys" / "k0.npz").resolve())
    assert keys[1].npz == str((tmp_path / "studies" / "k1.npz").resolve())


def load_config_from(tmp_path: Path, data: dict):
    p = tmp_path / "cfg.yaml"
    p.write_text(yaml.safe_dump(data))
    return load_config(p)


def test_base_as_an_axis_and_labels(tmp_path):
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(base_config()))
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(base_config(stages={"matcher": "flow"})))
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"axes": {"base": ["a.yaml", "b.yaml"]}, "repeats": 1}))
    study = load_study(path)
    assert [c.values["base"] for c in study.cells] == ["a", "b"]
    assert study.cells[1].resolved.stages["matcher"].name == "flow"
    assert study.compare == ["base"]


def test_missing_files_skip(tmp_path):
    path = write_study(tmp_path, missing_files="skip",
                       axes={"mesh": ["icosphere:1", "absent/mesh.obj"]})
    study = load_study(path)
    assert len(study.cells) == 1 and len(study.skipped) == 1
    assert "absent/mesh.obj is absent" in study.skipped[0][1]


def test_validate_says_which_cells_a_study_will_skip(tmp_path, capsys):
    from polarinterp.cli import main

    path = write_study(tmp_path, missing_files="skip",
                       axes={"mesh": ["icosphere:1", "absent/mesh.obj"]})
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{path}: ok (1 cells will be skipped: ") and "absent/mesh.obj" in out


def _issues(path: Path) -> list:
    with pytest.raises(ConfigValidationError) as err:
        load_study(path)
    return list(err.value.issues)


def test_invalid_studies_report_every_issue_with_key_paths(tmp_path):
    path = write_study(
        tmp_path,
        base=base_config(backends={"lp": "highs-lp"}),
        axes={
            "stages.matchr": ["lp"],  # unknown axis key
            "frames": [3, "three"],  # wrong value type
            "stages.matcher": ["lp", "milp"],  # milp needs an lp backend with 'milp'
        },
        exclude=[{"frames": 5}],
    )
    issues = {i.path: i for i in _issues(path)}
    assert set(issues) == {"axes.stages.matchr", "axes.frames[1]", "axes.stages.matcher[1]",
                           "exclude[0].frames"}
    assert "did you mean 'matcher'" in issues["axes.stages.matchr"].suggestion
    assert "valid integer" in issues["axes.frames[1]"].message
    cap = issues["axes.stages.matcher[1]"]
    assert "lacks 'milp' required by matcher 'milp'" in cap.message
    assert "stages.matcher=milp" in cap.message  # the cell's values
    assert "highs-milp" in cap.suggestion
    assert all(i.file == str(path) for i in issues.values())


def test_invalid_structure(tmp_path):
    path = write_study(tmp_path, repeats=0, axes={"N": []}, zip=[["N"]], timeout_s=-1)
    paths = {i.path for i in _issues(path)}
    assert {"repeats", "timeout_s", "zip[0]"} <= paths
    path = write_study(tmp_path, axes={"N": [4], "frames": [3, 4]}, zip=[["N", "frames"]],
                       reference={"frames": 9})
    issues = {i.path: i.message for i in _issues(path)}
    assert "equal lengths" in issues["zip[0]"] and "not a value" in issues["reference.frames"]


def test_duplicate_cells_and_missing_base_keys(tmp_path):
    path = write_study(tmp_path, axes={"backends.poisson": ["scipy-direct", None]},
                       base=base_config(backends={}))
    study = load_study(path)  # the default poisson backend is not scipy-direct here
    assert len(study.cells) == 2
    default = study.cells[1].resolved.backends["poisson"].name
    path = write_study(tmp_path, axes={"backends.poisson": [default, None]},
                       base=base_config(backends={}))
    assert "resolve to the same run" in _issues(path)[0].message
    cfg = base_config()
    del cfg["mesh"]
    issues = _issues(write_study(tmp_path, base=cfg, axes={"N": [4]}))
    assert issues[0].path == "base.mesh" and "as an axis" in issues[0].suggestion


def test_cli_exits_2_and_writes_nothing(tmp_path, capsys):
    path = write_study(tmp_path, axes={"stages.matcher": ["lp", "nope"]})
    out = tmp_path / "out"
    assert main(["study", str(path), "-o", str(out), "--sync"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("polarinterp: error: ") and err.count("\n") == 1
    assert "axes.stages.matcher[1]: unknown matcher 'nope'" in err
    assert not out.exists()
    assert main(["validate", str(path)]) == 2
    assert "axes.stages.matcher[1]" in capsys.readouterr().err
    good = write_study(tmp_path, "good.yaml", axes={"stages.matcher": ["lp", "flow"]})
    assert main(["validate", "--json", str(good), "configs/example.yaml"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] and report["files"][str(good)] == []


@pytest.mark.parametrize("name", ["poisson", "matching", "sync", "fig16"])
def test_shipped_studies_validate(name):
    """Every shipped study resolves; cells on absent shared files are skipped, not errors."""
    study = load_study(Path(__file__).resolve().parents[1] / "studies" / f"{name}.yaml")
    assert study.name == name
    if name == "fig16":
        assert study.model.cache_meshes == 0 and study.compare == ["base"]
        assert len(study.cells) + len(study.skipped) == 28  # 14 meshes × paper, fast
        return
    axis = study.compare[0]
    assert len(study.axis(axis).values) >= 3
    builtin = [c for c in study.cells if not str(c.resolved.mesh.path or "")]
    assert len(builtin) == 4 * len(study.axis(axis).values)  # the four built-in meshes
    assert len(study.cells) + len(study.skipped) == 7 * len(study.axis(axis).values)


def test_a_study_with_too_many_cells_is_refused_before_they_are_made(tmp_path) -> None:
    import time

    from polarinterp.study.model import MAX_CELLS

    t0 = time.perf_counter()
    with pytest.raises(ConfigValidationError) as err:
        load_study(write_study(tmp_path, seeds=100_000_000))
    assert f"seeds: seeds must be between 1 and {MAX_CELLS:,} (one cell each), got 100,000,000" \
        in str(err.value)
    axes = {"frames": list(range(2, 202)), "seed": list(range(100))}  # 200 × 100
    with pytest.raises(ConfigValidationError) as err:
        load_study(write_study(tmp_path, "grid.yaml", axes=axes))
    assert ("axes: the study has 20,000 cells (the product of its axes: 200 × 100); at most "
            "10,000 — split it into several studies, or zip or exclude axes") in str(err.value)
    assert time.perf_counter() - t0 < 30  # refused up front, not after expanding the cells


@pytest.mark.parametrize(("study", "line"), [
    ({"axes": {"frames": {"values": [2, 3], "labels": ["a"]}}},
     "axes.frames: 1 labels for 2 values"),
    ({"seeds": "abc"}, "seeds: input should be a valid integer"),
    ({"seeds": [1, "x"]}, "seeds[1]: input should be a valid integer"),
])  # fmt: skip
def test_union_errors_name_the_key_not_pydantics_member_tags(tmp_path, study, line) -> None:
    """One line at the key the user wrote (no 'axes.frames.list[any]' or
    'function-after[…]' from pydantic's union members, no second line for the member the
    input did not mean)."""
    issues = [f"{i.path}: {i.message}" for i in _issues(write_study(tmp_path, **study))]
    assert len(issues) == 1 and issues[0].startswith(line), issues


def test_validate_checks_every_cell_as_run_would_before_solving(tmp_path, capsys):
    """A cell whose prescribed indices break the index theorem at its N: validate names it
    (it said ok, and the study then failed those cells); --no-files skips the check."""
    path = write_study(tmp_path, axes={"N": [base_config()["N"], 3]})
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{path}: cell 1 (N=3): keyframes[0].design: "
                                                   "indices violate the index theorem"), lines
    assert main(["validate", "--no-files", str(path)]) == 0


@pytest.mark.parametrize("child_first", [True, False])
def test_a_child_axis_edits_its_parent_axis_value_in_either_order(tmp_path, child_first):
    """stages.matcher.options.loops before stages.matcher was replaced by the matcher's
    value silently (the results column still said nonzero), and an invalid child value
    passed validate."""
    child = ("stages.matcher.options.loops", ["nonzero"])
    parent = ("stages.matcher", ["lp", {"name": "milp", "backend": "highs-milp"}])
    axes = dict([child, parent] if child_first else [parent, child])
    study = load_study(write_study(tmp_path, axes=axes))
    for cell in study.cells:
        assert cell.config["stages"]["matcher"]["options"]["loops"] == "nonzero"
        assert cell.resolved.stages["matcher"].options["loops"] == "nonzero"
    bad = dict([("stages.matcher.options.time_limit", ["fast"]), parent] if child_first
               else [parent, ("stages.matcher.options.time_limit", ["fast"])])  # fmt: skip
    assert any("time_limit" in i.message for i in _issues(write_study(tmp_path, axes=bad)))


def test_duplicate_cells_name_each_other_and_a_bad_axis_key_is_one_issue(tmp_path):
    path = write_study(tmp_path, axes={"backends.poisson": ["scipy-direct", "cholespy",
                                                            "scipy-direct"]})  # fmt: skip
    issues = [i for i in _issues(path) if "same run" in i.message]
    assert len(issues) == 1 and issues[0].message.startswith(
        "cell 0 (backends.poisson=scipy-direct) and the cell backends.poisson=scipy-direct")
    typo = write_study(tmp_path, axes={"backends.poison": ["scipy-direct", "cholespy"],
                                       "N": [1, 4]})  # fmt: skip
    found = _issues(typo)
    assert "did you mean 'poisson'" in str(found[0]) + str(found[0].suggestion)
    assert not any("same run" in i.message for i in found)  # no cascade of coinciding cells
