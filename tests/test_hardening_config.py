"""Hostile configs and command-line values: one line, exit 2, nothing written.

``validate`` must refuse everything ``run`` refuses before solving, so most cases are
checked through both commands.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from polarinterp.cli import main
from polarinterp.config import ConfigValidationError, load_config

GOOD = (
    "mesh: icosphere:1\nN: 4\nframes: 4\nseed: 0\nkeyframes:\n"
    "  - design: {method: smoothest}\n"
    "  - design: {method: smoothest, constraints: [{face: 0, angle: 0.5}]}\n"
)


def _cfg(tmp_path: Path, text: str | bytes, name: str = "c.yaml") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


def _one_line(capsys, rc: int, pattern: str) -> str:
    import re

    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln]
    assert len(lines) == 1, err
    assert re.search(pattern, lines[0], flags=re.IGNORECASE), err
    return lines[0]


def _both(tmp_path: Path, cfg: Path, capsys, pattern: str) -> None:
    """validate and run both refuse, in one line each; run writes nothing."""
    _one_line(capsys, main(["validate", str(cfg)]), pattern)
    out = tmp_path / "out"
    line = _one_line(capsys, main(["run", str(cfg), "-o", str(out), "-q"]), pattern)
    assert line.startswith("polarinterp: error: ")
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (GOOD.replace("frames: 4", "frames: true"), r"frames: Input should be a valid integer"),
        (GOOD.replace("N: 4", "N: '4'"), r"N: Input should be a valid integer"),
        (GOOD.replace("N: 4", "N: 4.0"), r"N: Input should be a valid integer"),
        (GOOD.replace("seed: 0", "seed: -1"), r"seed: Input should be greater than or equal to 0"),
        (GOOD.replace("seed: 0", f"seed: {2**64}"), r"seed: Input should be less than or equal"),
        (GOOD.replace("angle: 0.5", "angle: .inf"), r"angle: Input should be a finite number"),
        (GOOD.replace("angle: 0.5", "angle: 1.0e+300"), r"angle: Input should be less than"),
        (GOOD.replace("angle: 0.5", "vector: [1, 0, .nan]"), r"vector: vector components"),
        (GOOD.replace("angle: 0.5", "angle: '0.5'"), r"angle: Input should be a valid number"),
        (GOOD + "output: {rawfield: 1}\n", r"output.rawfield: Input should be a valid boolean"),
        (GOOD.replace("seed: 0", "seed: 0\nseed: 1"), r"duplicate key 'seed' \(line 5; first"),
        (GOOD.replace("frames: 4", "frames: 10000000"), r"needs about .* of memory .* available"),
        (
            GOOD.replace(
                "{method: smoothest}",
                "{method: prescribed, singularities: [{vertex: 0, index: 99999999999999999999}]}",
            ),
            r"index numerator 99999999999999999999 is out of range",
        ),
        (
            GOOD.replace("{method: smoothest}", "{method: prescribed, singularities: "
                         "[{vertex: 999999999999999999999, index: 1}]}"),
            r"vertex 999999999999999999999 (is )?out of range \(the mesh has 42",
        ),
        (
            GOOD.replace("face: 0,", "face: 99999999999999999999999,"),
            r"face 99999999999999999999999 (is )?out of range \(the mesh has 80 faces\)",
        ),
        (GOOD.replace("angle: 0.5", "vector: [0, 0, 0]"),
         r"keyframes\[1\].design.constraints: vector of face 0 is zero$"),
        (GOOD.replace("{face: 0, angle: 0.5}", "{face: 3, angle: 0.5}, {face: 3, angle: 1.0}"),
         r"keyframes\[1\].design.constraints: face 3 is given twice$"),
        (GOOD.replace("N: 4", "N: " + "4" * 5000), r"invalid YAML: an integer of thousands"),
        (GOOD.replace("frames: 4", "frames: 2024-02-30"), r"invalid YAML: day is out of range"),
        (GOOD.replace("seed: 0", "seed: 0x" + "f" * 5000),
         r"seed: input should be less than .* \(got \(an integer of about 6021 digits\)\)"),
        (GOOD.replace("frames: 4", "frames: 1" + "0" * 400),
         r"frames: input should be less than or equal to 100000000"),
        (GOOD.replace("{method: smoothest}", "{method: prescribed, singularities: "
                      "[{vertex: 0x" + "f" * 5000 + ", index: 1}]}", 1),
         r"vertex \(an integer of about 6021 digits\) (is )?out of range"),
        ("mesh: annulus:8\nN: 4\nframes: 3\nkeyframes:\n"
         "  - design: {method: prescribed, singularities: [], boundary_indices: {0: -1, '0': 2}}\n"
         "  - design: {method: smoothest}\n",
         r"boundary_indices: id 0 is given twice"),
    ],
)
def test_bad_values_are_refused_by_validate_and_run(
    tmp_path: Path, capsys, text: str, pattern: str
) -> None:
    _both(tmp_path, _cfg(tmp_path, text), capsys, pattern)


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
        (b"mesh: icosphere\n\x00\x01\x02", r"binary file, not YAML text \(NUL byte on line 2\)"),
        (b"mesh: ico\xffsphere\n", r"not UTF-8 text: byte 0xff on line 1, column 10"),
        (b"a: [" * 200 + b"1" + b"]" * 200, r"nesting deeper than 64 levels"),
        (
            b'a: &a ["x","x","x","x","x","x","x","x","x","x"]\n'
            + b"".join(
                f"{c}: &{c} [{','.join(['*' + p] * 10)}]\n".encode()
                for p, c in zip("abcdefgh", "bcdefghi", strict=True)
            ),
            r"holds more than 1000000 values, counting those its YAML aliases repeat",
        ),
        (b"a: !!python/object:os.system {}\n", r"invalid YAML: could not determine a constructor"),
        (b"? [1, 2]\n: x\n", r"mapping key must be a scalar|invalid YAML"),
    ],
)
def test_hostile_yaml_is_one_line(tmp_path: Path, capsys, data: bytes, pattern: str) -> None:
    _both(tmp_path, _cfg(tmp_path, data), capsys, pattern)


def test_exponent_notation_is_a_number_as_in_yaml_1_2(tmp_path: Path, capsys) -> None:
    from polarinterp.config.yaml_io import load_yaml_text

    got = load_yaml_text("a: [1e-3, 1E5, 1.0e3, -2.5e+2, .5e1, 12, 1.5, 1e, e5, 0x1f]", "x")
    assert got["a"] == [0.001, 100000.0, 1000.0, -250.0, 5.0, 12, 1.5, "1e", "e5", 31]
    assert [type(v) for v in got["a"][5:7]] == [int, float]
    assert main(["validate", str(_cfg(tmp_path, GOOD.replace("angle: 0.5", "angle: 1e-3")))]) == 0
    _one_line(capsys, main(["validate", str(_cfg(tmp_path, GOOD.replace("N: 4", "N: 4e0")))]),
              r"N: Input should be a valid integer")  # fmt: skip


def test_dumped_yaml_reads_back_equal() -> None:
    """Strings that read as exponent floats are quoted when dumped (a kept cell's
    config.yaml, a study's text)."""
    from polarinterp.config.yaml_io import dump_yaml, load_yaml_text

    data = {"a": "1e3", "b": 1e-3, "c": ["2.5E1", 7, "x"], "d": {"e": "-1.0e-2"}}
    assert load_yaml_text(dump_yaml(data), "x") == data


def test_yaml_merge_keys_are_not_duplicates(tmp_path: Path) -> None:
    text = GOOD.replace(
        "  - design: {method: smoothest}\n",
        "  - design: &d {method: smoothest}\n",
    ).replace(
        "  - design: {method: smoothest, constraints: [{face: 0, angle: 0.5}]}\n",
        "  - design: {<<: *d, constraints: [{face: 0, angle: 0.5}]}\n",
    )
    cfg = load_config(_cfg(tmp_path, text))
    assert cfg.keyframes[1].design.constraints[0].angle == 0.5


def test_config_fifo_and_device_are_refused(tmp_path: Path, capsys) -> None:
    fifo = tmp_path / "p.yaml"
    os.mkfifo(fifo)
    _one_line(capsys, main(["validate", str(fifo)]), r"a FIFO \(named pipe\), not a regular file")
    link = tmp_path / "z.yaml"
    link.symlink_to("/dev/zero")
    _one_line(capsys, main(["run", str(link), "-o", str(tmp_path / "o")]), r"character device")
    with pytest.raises(ConfigValidationError, match=r"a directory, not a regular file"):
        load_config(tmp_path)


@pytest.mark.parametrize(
    ("var", "value", "pattern"),
    [
        ("POLARINTERP_FACTOR_BUDGET_MB", value, r"environment variable "
         r"POLARINTERP_FACTOR_BUDGET_MB='[^']*' must be a number of MiB between 0 and 2\^40$")
        for value in ("abc", "nan", "inf", "-inf", "1e400", "-5", "1_0", "\u0664")
    ] + [
        (var, "99999999999999999999999", rf"environment variable {var}='9+' must be a positive "
         r"integer \(bytes\) of at most 4611686018427387904 \(2\^62\)$")
        for var in ("POLARINTERP_MAX_CONFIG_BYTES",)  # the input limit: below
    ],
)  # fmt: skip
def test_bad_environment_limits_are_one_line(tmp_path: Path, capsys, monkeypatch, var: str,
                                             value: str, pattern: str) -> None:  # fmt: skip
    monkeypatch.setenv(var, value)
    _both(tmp_path, _cfg(tmp_path, GOOD), capsys, pattern)


@pytest.mark.parametrize(("mesh", "faces"), [
    ('"torus:100000"', "10,000,000,000"), ('"genus2:100000"', "1,000,000,000,000"),
    ("{name: genus, options: {genus: 256, resolution: 200}}", "369,760,000"),
    ('"disk:2000"', "24,000,000"),
])  # fmt: skip
def test_a_built_in_mesh_too_large_is_refused_before_it_is_built(tmp_path: Path, capsys,
                                                                  mesh: str, faces: str) -> None:
    text = GOOD.replace("mesh: icosphere:1", f"mesh: {mesh}")
    _both(tmp_path, _cfg(tmp_path, text), capsys,
          rf"mesh: built-in mesh '.*' would have {faces} faces; built-in meshes have at most "
          r"16,777,216 \(give a smaller parameter, or a mesh file\)$")  # fmt: skip
    _one_line(capsys, main(["analyze", "torus:8000", str(tmp_path / "f.npz")]),
              r"built-in mesh 'torus:8000' would have 64,000,000 faces")  # fmt: skip


def test_built_in_face_counts_are_exact() -> None:
    from polarinterp.mesh import TriMesh
    from polarinterp.mesh.generate import builtin_faces

    for name, genus, param in [("torus", None, 7), ("torus", None, 10), ("disk", None, 5),
                               ("annulus", None, 3), ("icosphere", None, 3), ("genus", 2, 3),
                               ("genus", 3, 4), ("genus", 5, 2), ("torus", None, None)]:
        spec = f"{name}{genus or ''}" + (f":{param}" if param is not None else "")
        assert TriMesh.builtin(spec).n_faces == builtin_faces(name, genus, param), spec


def test_validate_names_a_design_key_once(tmp_path: Path, capsys) -> None:
    cfg = _cfg(tmp_path, GOOD.replace("angle: 0.5", "vector: [0, 0, 0]"))
    line = _one_line(capsys, main(["validate", str(cfg)]), "vector of face 0 is zero")
    assert line == f"{cfg}: keyframes[1].design.constraints: vector of face 0 is zero"


def test_an_unset_environment_variable_in_a_path_is_named(tmp_path: Path, capsys,
                                                          monkeypatch) -> None:  # fmt: skip
    monkeypatch.delenv("POLARINTERP_TEST_UNSET", raising=False)
    cfg = _cfg(tmp_path, GOOD.replace("mesh: icosphere:1", "mesh: ${POLARINTERP_TEST_UNSET}/m.obj"))
    _both(tmp_path, cfg, capsys, r"mesh file not found: .*\$\{POLARINTERP_TEST_UNSET\}/m.obj "
          r"\(environment variable POLARINTERP_TEST_UNSET is not set\)$")  # fmt: skip


def test_a_missing_file_says_when_a_variables_default_was_used(tmp_path: Path, capsys,
                                                                monkeypatch) -> None:  # fmt: skip
    monkeypatch.delenv("POLARINTERP_TEST_UNSET", raising=False)
    cfg = _cfg(tmp_path, GOOD.replace("icosphere:1", "${POLARINTERP_TEST_UNSET:-../x}/m.obj"))
    line = _one_line(capsys, main(["validate", str(cfg)]),
                     r"mesh file not found: \S*/x/m\.obj \(environment variable "
                     r"POLARINTERP_TEST_UNSET is not set: its default was used\)$")  # fmt: skip
    assert "/../" not in line  # the path as it is, not as the config spelled it


def test_control_characters_never_reach_the_terminal(tmp_path: Path, capsys) -> None:
    """A key with a newline and an ESC, a file name with a colour code: one line each,
    the control characters escaped."""
    cfg = _cfg(tmp_path, GOOD + '"bad\\nkey\\x1b[31m": 1\n')
    line = _one_line(capsys, main(["validate", str(cfg)]), r"unknown key")
    assert "\x1b" not in line and "bad key\\x1b[31m" in line
    name = tmp_path / "x\x1b[31my.yaml"
    line = _one_line(capsys, main(["run", str(name), "-o", str(tmp_path / "o")]), "not found")
    assert "\x1b" not in line and "x\\x1b[31my.yaml" in line


@pytest.mark.parametrize(("dist", "why"), [("class", "is a Python keyword"),
                                           ("1abc", "is not a Python identifier"),
                                           ("polarinterp", "would shadow polarinterp"),
                                           ("numpy", "would shadow polarinterp")])  # fmt: skip
def test_new_plugin_refuses_unimportable_package_names(tmp_path: Path, capsys, dist: str,
                                                        why: str) -> None:  # fmt: skip
    rc = main(["new-plugin", dist, "--stage", "matcher", "--dir", str(tmp_path / "p")])
    _one_line(capsys, rc, rf"gives the import package '{dist}', which {why}")
    assert not (tmp_path / "p").exists()


@pytest.mark.parametrize(("mesh", "nu"), [("torus:010", 10), ("torus:8", 8), ("torus:0x10", None),
                                         ("torus:1_0", None), ("torus:1e1", None)])  # fmt: skip
def test_a_mesh_names_parameter_is_decimal(tmp_path: Path, mesh: str, nu: int | None) -> None:
    """``name:RES`` is read as builtin_mesh and the command line read it: decimal digits
    (``010`` is ten, not YAML 1.1's octal eight); other spellings are refused."""
    from polarinterp.config import resolve

    cfg = _cfg(tmp_path, GOOD.replace("mesh: icosphere:1", f'mesh: "{mesh}"'))
    if nu is None:
        with pytest.raises(ConfigValidationError, match=r"mesh.options.nu: input should be a "
                                                        r"valid integer"):  # fmt: skip
            resolve(load_config(cfg))
    else:
        assert resolve(load_config(cfg)).mesh.options == {"nu": nu}


def test_an_input_limit_too_large_to_read_is_refused(monkeypatch) -> None:
    from polarinterp.errors import InputError
    from polarinterp.io.files import MAX_LIMIT, input_limit

    monkeypatch.setenv("POLARINTERP_MAX_INPUT_BYTES", str(MAX_LIMIT))
    assert input_limit() == MAX_LIMIT
    for bad in ("1_000", "+5", "0x10"):  # Python's int() would take these
        monkeypatch.setenv("POLARINTERP_MAX_INPUT_BYTES", bad)
        with pytest.raises(InputError, match="must be a positive integer"):
            input_limit()
    monkeypatch.setenv("POLARINTERP_MAX_INPUT_BYTES", str(MAX_LIMIT + 1))
    with pytest.raises(InputError, match=r"POLARINTERP_MAX_INPUT_BYTES='\d+' must be a positive "
                                         r"integer \(bytes\) of at most"):  # fmt: skip
        input_limit()


def test_config_size_limit(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("POLARINTERP_MAX_CONFIG_BYTES", "64")
    with pytest.raises(ConfigValidationError, match=r"larger than the limit of 64 bytes"):
        load_config(_cfg(tmp_path, GOOD))


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (["--smoothest", "--seed=-1"], r"seed must be an integer in \[0, 2\*\*63 - 1\], got -1"),
        (["--smoothest", f"--seed={2**64}"], r"seed must be an integer in \[0, 2\*\*63 - 1\]"),
        (["--singularity", "20:99999999999999999999999"], r"index numerator .* out of range"),
        (["--singularity", "99999999999999999999999:1"], r"singularity vertex .* out of range"),
        (["--singularity", "20:0"], r"index numerator 0 is not a singularity"),
        (["--smoothest", "--align", "99999999999999999999999:0.1"], r"--align face .* range"),
        (["--smoothest", "--align", "0:1e308"], r"--align angle of face 0 .* must be a finite"),
        (["--smoothest", "--align", "0:nan"], r"--align angles must be finite"),
        (["--theta0", "inf"], r"theta0 \(radians\) must be a finite number"),
        (["--boundary", "0:1"], r"boundary loop 0 does not exist \(the mesh has 0\)"),
        (["--singularity", "1_0:1"],
         r"argument --singularity: --singularity must look like ID:INDEX, got '1_0:1'"),
        (["--smoothest", "--seed", "1_0"], r"argument --seed: '1_0' is not an integer"),
        (["--smoothest", "--seed", "\u0664"], r"argument --seed: '\u0664' is not an integer"),
        (["--smoothest", "--align", "0:1_0"], r"--align must look like ID:ANGLE"),
        (["--smoothest", "--margin", "0.0_5"], r"argument --margin: '0.0_5' is not a number"),
        (["--theta0", "3.14159265358979323846", "--singularity", "20:99999999999999999999999"],
         r"index numerator .* out of range"),  # M_PI's 21 digits are a number
    ],
)
def test_design_values(tmp_path: Path, capsys, args: list[str], pattern: str) -> None:
    out = tmp_path / "f.npz"
    rc = main(["design", "icosphere:2", "--N", "4", *args, "-o", str(out)])
    _one_line(capsys, rc, pattern)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_design_errors_name_the_config_file_and_key(tmp_path) -> None:
    """Indices that break the index theorem: the file, the keyframe's key, the cause."""
    from polarinterp.config import load_config
    from polarinterp.errors import TopologyError
    from polarinterp.run.runner import run_config

    cfg = tmp_path / "bad.yaml"
    cfg.write_text(
        "mesh: icosphere:2\nN: 4\nframes: 2\nkeyframes:\n"
        "  - design: {method: prescribed, singularities: [{vertex: 3, index: 1}]}\n"
        "  - design: {method: smoothest}\n"
    )
    with pytest.raises(TopologyError) as exc:
        run_config(load_config(cfg))
    msg = str(exc.value)
    assert msg.startswith(f"{cfg}: keyframes[0].design: ") and "index theorem" in msg


DISK = "mesh: disk:4\nN: 4\nframes: 4\nkeyframes:\n  - design: {D0}\n  - design: {D1}\n"


@pytest.mark.parametrize(
    ("k0", "k1", "pattern"),
    [  # indices no legal field on the mesh carries: validate says so, as run does
        ("{method: prescribed, singularities: [{vertex: 0, index: 4}]}",
         "{method: smoothest}",
         r"keyframes\[0\]\.design: vertex 0 \(index \+4/4, 6 edges\): the indices cannot be "
         r"realised"),
        ("{method: smoothest}",
         "{method: prescribed, singularities: [{vertex: 0, index: 3}, {vertex: 1, index: 2}]}",
         r"keyframes\[1\]\.design: .*cannot be realised"),
        ("{method: prescribed, singularities: [], boundary_indices: [9]}",
         "{method: smoothest}",
         r"keyframes\[0\]\.design: .*(boundary loop 0|index theorem|must sum)"),
    ],
)  # fmt: skip
def test_validate_refuses_unrealisable_indices_as_run_does(tmp_path, capsys, k0, k1, pattern):
    cfg = _cfg(tmp_path, DISK.replace("{D0}", k0).replace("{D1}", k1))
    _both(tmp_path, cfg, capsys, pattern)


def test_dict_loop_indices_run_and_validate(tmp_path, capsys) -> None:
    """boundary_indices as a mapping (loop: numerator): validate and run both accept it."""
    cfg = _cfg(tmp_path, "mesh: annulus:4\nN: 4\nframes: 2\nkeyframes:\n"
                         "  - design: {method: prescribed, boundary_indices: {0: 2}}\n"
                         "  - design: {method: smoothest}\n")  # fmt: skip
    assert main(["validate", str(cfg)]) == 0, capsys.readouterr().err
    assert main(["run", str(cfg), "-o", str(tmp_path / "out"), "-q"]) == 0, capsys.readouterr().err


def test_run_names_a_study_file_as_one(tmp_path: Path, capsys) -> None:
    cfg = _cfg(tmp_path, "axes: {N: [2, 4]}\nbase: {}\n")  # validate checks it as a study
    rc = main(["run", str(cfg), "-o", str(tmp_path / "o"), "-q"])
    _one_line(capsys, rc, r"this is a study file \(it has 'axes'\), not a run config: run it "
              r"with 'polarinterp study FILE -o DIR'")  # fmt: skip


def test_a_path_that_is_no_regular_file_says_what_it_is(tmp_path: Path, capsys) -> None:
    (tmp_path / "d.obj").mkdir()
    cfg = _cfg(tmp_path, GOOD.replace("icosphere:1", str(tmp_path / "d.obj")))
    _one_line(capsys, main(["validate", str(cfg)]), r"mesh file .*d\.obj is a directory")
    fifo = tmp_path / "k.npz"
    os.mkfifo(fifo)
    cfg = _cfg(tmp_path, GOOD.replace("- design: {method: smoothest}\n", f"- npz: {fifo}\n", 1))
    _one_line(capsys, main(["validate", str(cfg)]), r"npz: file .*k\.npz is not a regular file")


def test_a_mesh_variable_holding_a_path_is_a_path(tmp_path: Path, capsys, monkeypatch) -> None:
    from polarinterp.io.mesh_io import save_mesh
    from polarinterp.mesh.generate import icosphere

    save_mesh(tmp_path / "m.obj", *icosphere(1))
    cfg = _cfg(tmp_path, GOOD.replace("icosphere:1", "${MESH}"))
    monkeypatch.setenv("MESH", str(tmp_path / "m.obj"))
    assert load_config(cfg).mesh.path == tmp_path / "m.obj"
    monkeypatch.setenv("MESH", "torus")
    assert load_config(cfg).mesh.name == "torus"
    monkeypatch.delenv("MESH")
    _one_line(capsys, main(["validate", str(cfg)]), r"environment variable MESH is not set")


def test_a_field_file_under_the_other_key_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "k.npz"
    assert main(["design", "icosphere:1", "--N", "4", "--smoothest", "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    cfg = _cfg(tmp_path, GOOD.replace("- design: {method: smoothest}\n", f"- rawfield: {out}\n"))
    line = _one_line(capsys, main(["run", str(cfg), "-o", str(tmp_path / "o"), "-q"]),
                     r"keyframes\[0\].rawfield: .*k\.npz is not a \.rawfield file")  # fmt: skip
    assert "give it as 'npz:'" in line


@pytest.mark.parametrize("where", [".", "absolute"])
def test_the_current_directory_is_never_the_output(tmp_path: Path, capsys, monkeypatch,
                                                   where: str) -> None:  # fmt: skip
    here = tmp_path / "empty"
    here.mkdir()
    monkeypatch.chdir(here)
    target = "." if where == "." else str(here)
    rc = main(["run", "--example", "-o", target, "-q"])
    _one_line(capsys, rc, r"the output directory is the current directory or holds it")
    assert here.is_dir() and list(here.iterdir()) == []
    rc = main(["run", "--example", "-o", str(tmp_path), "-q", "--overwrite"])  # holds it
    _one_line(capsys, rc, r"current directory or holds it")


def test_a_huge_user_string_in_a_message_is_cut(tmp_path: Path, capsys) -> None:
    """A 100 000-character mesh path was echoed whole (10 MB lines for a 10 MB string)."""
    from polarinterp.cli import MAX_LINE

    path = tmp_path / "c.yaml"
    name = "m" * 100_000
    path.write_text(f"mesh: {name}.obj\nN: 4\nframes: 2\nkeyframes:\n"
                    "  - design: {method: smoothest}\n  - design: {method: smoothest}\n")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) <= MAX_LINE + 30
    assert err.startswith("polarinterp: error: ") and "characters left out" in err
    assert str(tmp_path) in err  # the start still names the file
