"""``polarinterp plugins``, ``validate`` and ``schema``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import yaml
from conftest import config_missing_shared

from polarinterp.cli import COMMANDS
from polarinterp.cli import plugins as cli_plugins
from polarinterp.cli import schema as cli_schema
from polarinterp.cli import validate as cli_validate
from polarinterp.registry import AUTOLOAD_ENV

catalog = pytest.importorskip("polarinterp.backends")

REPO = Path(__file__).resolve().parents[1]
GOOD = {
    "mesh": "disk",
    "N": 1,
    "frames": 4,
    "keyframes": [{"design": {"method": "smoothest"}}, {"design": {"method": "smoothest"}}],
}


def run(argv: list[str]) -> int:
    """Run one of this module's subcommands through its own ``register``."""
    parser = argparse.ArgumentParser(prog="polarinterp")
    sub = parser.add_subparsers(dest="command")
    for mod in (cli_plugins, cli_validate, cli_schema):
        mod.register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


@pytest.fixture(autouse=True)
def _no_autoload(monkeypatch) -> None:
    monkeypatch.setenv(AUTOLOAD_ENV, "1")


def test_commands_are_wired() -> None:
    assert {"plugins", "validate", "schema"} <= set(COMMANDS)


def test_plugins_json_lists_every_catalog_backend(capsys) -> None:
    assert run(["plugins", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    backends = {(r["kind"], r["name"]): r for r in rows if r["type"] == "backend"}
    assert set(backends) == {(c.kind, c.name) for c in catalog.BUILTIN_BACKENDS}
    for cls in catalog.BUILTIN_BACKENDS:
        row = backends[(cls.kind, cls.name)]
        assert row["available"] == cls.available()
        assert row["capabilities"] == sorted(cls.capabilities)
        assert row["provider"]["distribution"] == "polarinterp"
        assert row["provider"]["version"] == "0.1.0"
    assert {"name", "kind", "provider", "available", "capabilities", "default"} <= set(rows[0])
    for kind in {r["kind"] for r in rows if r["type"] in ("backend", "stage")}:
        # exactly one default per kind: the one a config that names none gets
        assert sum(r["default"] for r in rows if r["kind"] == kind) == 1, kind


def test_plugins_table_and_filter(capsys) -> None:
    assert run(["plugins", "--type", "backend"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == [
        "TYPE", "KIND", "NAME", "DEFAULT", "AVAILABLE", "PROVIDER", "CAPABILITIES", "BACKENDS",
        "CODE", "REASON",
    ]
    milp = next(line for line in out if " highs-milp " in line)
    assert milp.split()[:5] == ["backend", "lp", "highs-milp", "-", "yes"]
    lp = next(line for line in out if " highs-lp " in line)
    assert lp.split()[:5] == ["backend", "lp", "highs-lp", "yes", "yes"]
    assert "lp,milp" in milp and "polarinterp 0.1.0" in milp
    assert all(line.startswith("backend") for line in out[1:])


def test_plugins_table_names_what_a_stage_needs_of_its_backends(capsys) -> None:
    assert run(["plugins", "--type", "stage"]) == 0
    out = capsys.readouterr().out.splitlines()
    col = out[0].index("BACKENDS")  # the provider's cell holds a space: cut by position
    cells = {tuple(line.split()[1:3]): line[col:].split()[0] for line in out[1:]}
    assert cells[("matcher", "milp")] == "lp(milp)"
    assert cells[("matcher", "lp")] == "lp"
    assert cells[("splatter", "geodesic")] == "geodesic(paths)"
    assert cells[("synchronizer", "sdp")] == "sdp(complex_hermitian,fixed)"
    assert cells[("reconstructor", "tree")] == "-"
    from polarinterp.cli.plugins import _backends  # a run-wide kind is marked with "+"

    assert _backends({"backend_kind": "lp", "required_capabilities": ["milp"],
                      "uses": ["poisson"]}) == "lp(milp)+poisson"  # fmt: skip
    assert _backends({"backend_kind": None, "uses": ["poisson", "sdp"]}) == "+poisson+sdp"


def test_validate_exit_codes_and_one_error_per_line(tmp_path, capsys) -> None:
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(GOOD))
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(dict(GOOD, N="x", output={"rawfeld": True})))
    assert run(["validate", str(good)]) == 0
    assert capsys.readouterr().out == f"{good}: ok\n"
    assert run(["validate", str(good), str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.out == f"{good}: ok\n"
    lines = captured.err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith(f"{bad}: N: input should be a valid integer")
    assert lines[1].startswith(f"{bad}: output.rawfeld: unknown key 'rawfeld'")
    assert "did you mean 'rawfield'" in lines[1]


def test_validate_json_and_resolved(tmp_path, capsys) -> None:
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(GOOD))
    assert run(["validate", "--json", str(good), str(tmp_path / "none.yaml")]) == 2
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] is False
    assert report["files"][str(good)] == []
    assert report["files"][str(tmp_path / "none.yaml")][0].endswith("config file not found")
    assert run(["validate", "-q", "--resolved", str(good)]) == 0
    resolved = json.loads(capsys.readouterr().out)[str(good)]
    assert resolved["mesh"]["name"] == "disk" and resolved["mesh"]["options"] == {"rings": 10}
    assert run(["validate", "--resolved", str(good)]) == 0  # without -q: stdout is the JSON
    out = capsys.readouterr()
    assert json.loads(out.out)[str(good)]["N"] == GOOD["N"] and f"{good}: ok" in out.err


def test_validate_every_shipped_config(capsys) -> None:
    configs = sorted(
        str(p) for p in (REPO / "configs").glob("*.yaml") if config_missing_shared(p) is None
    )
    assert len(configs) >= 3
    assert run(["validate", *configs]) == 0
    assert capsys.readouterr().err == ""


def test_schema(capsys) -> None:
    assert run(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["$schema"].startswith("https://json-schema.org/")
    assert {"mesh", "N", "frames", "keyframes", "stages", "backends"} <= set(schema["properties"])
    assert schema["additionalProperties"] is False
    assert run(["schema", "--plugins"]) == 0
    extra = json.loads(capsys.readouterr().out)["x-polarinterp-options"]
    assert "presolve" in extra["backends"]["lp"]["highs-lp"]["properties"]
    assert "subdivisions" in extra["meshes"]["icosphere"]["properties"]
    assert run(["schema", "--resolved"]) == 0
    assert "missing_stages" in json.loads(capsys.readouterr().out)["properties"]


def test_main_dispatches_validate(tmp_path, capsys) -> None:
    from polarinterp.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("N: 1\n")
    try:
        code = main(["validate", str(bad)])
    except ImportError as err:  # another subcommand's module is not in place yet
        pytest.skip(f"CLI dispatcher cannot import every subcommand: {err}")
    assert code == 2
    assert "mesh: required key is missing" in capsys.readouterr().err


def test_plugins_lists_a_broken_plugin_as_failed(tmp_path, monkeypatch, capsys) -> None:
    from polarinterp.testing.doubles import write_fake_distribution

    write_fake_distribution(tmp_path, "broken-dist", "0.3", {"broken": "broken_cli_mod"},
                            {"broken_cli_mod.py": "raise ImportError('needs libfoo')\n"})
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(AUTOLOAD_ENV)
    assert run(["plugins", "--type", "failed"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2
    assert out[1].split()[:5] == ["failed", "-", "broken", "-", "failed"]
    assert "broken-dist 0.3" in out[1]
    assert run(["plugins", "--json", "--type", "failed"]) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row["description"].startswith("ImportError: needs libfoo (at ")
    assert row["description"].endswith("/broken_cli_mod.py:1)")  # where the plugin failed


def test_validate_reports_broken_plugins_as_one_warning_line(tmp_path, monkeypatch,
                                                             capsys) -> None:
    from polarinterp.testing.doubles import write_fake_distribution

    write_fake_distribution(tmp_path / "site", "broken-dist", "0.3", {"broken": "broken_v_mod"},
                            {"broken_v_mod.py": "raise ImportError('needs libfoo')\n"})
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.delenv(AUTOLOAD_ENV)
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(GOOD))
    needs = tmp_path / "needs.yaml"
    needs.write_text(yaml.safe_dump(dict(GOOD, plugins=["broken"])))
    assert run(["validate", str(good)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == ["polarinterp: warning: broken-dist 0.3 (entry point 'broken') failed to "
                   "import: ImportError: needs libfoo (at site/broken_v_mod.py:1); it is ignored "
                   "unless a config needs it"]
    assert run(["validate", str(needs)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith(f"{needs}: plugins[0]: broken-dist 0.3 (entry point 'broken') "
                              "failed to import")
