"""The third-party template: discovered through its entry point, listed, selected by YAML.

The template is "installed" hermetically: its ``src/`` goes on ``sys.path`` and a
``*.dist-info`` built from its own ``pyproject.toml`` declares the entry point, which
is all :mod:`importlib.metadata` needs (no pip, no network, no build).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib
import yaml

from polarinterp.config import ConfigValidationError, load_config, resolve
from polarinterp.registry import AUTOLOAD_ENV, ENTRY_POINT_GROUP, get_plugin_manager
from polarinterp.run import assemble
from polarinterp.testing import matching_problem, transport_case
from polarinterp.testing.doubles import write_fake_distribution

pytest.importorskip("polarinterp.backends")

REPO = Path(__file__).resolve().parents[1]
TEMPLATE = REPO / "examples" / "plugin-template"
PROJECT = tomllib.loads((TEMPLATE / "pyproject.toml").read_text())["project"]

CONFIG = {
    "mesh": "icosphere",
    "N": 1,
    "frames": 4,
    "keyframes": [{"design": {"method": "smoothest"}}, {"design": {"method": "smoothest"}}],
    "plugins": ["polarinterp-template"],
    "stages": {"matcher": {"name": "template-transport", "backend": "scipy-linprog",
                           "options": {"integrality_tolerance": 1e-7}}},
}


@pytest.fixture
def installed(tmp_path, monkeypatch) -> Path:
    """The template visible to importlib.metadata, as if pip-installed."""
    eps = PROJECT["entry-points"][ENTRY_POINT_GROUP]
    info = write_fake_distribution(tmp_path / "site", PROJECT["name"], PROJECT["version"], eps)
    monkeypatch.syspath_prepend(str(TEMPLATE / "src"))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    return info


def test_template_declares_an_entry_point_in_our_group() -> None:
    assert PROJECT["entry-points"][ENTRY_POINT_GROUP] == {"template": "polarinterp_template.plugin"}
    assert any(dep.startswith("polarinterp") for dep in PROJECT["dependencies"])


def test_registry_discovers_the_template(installed) -> None:
    pm = get_plugin_manager()
    assert pm.failed == {}
    backend = pm.backend("lp", "scipy-linprog")
    stage = pm.stage("matcher", "template-transport")
    for rec in (backend, stage):
        assert rec.provider is not None and not rec.provider.builtin
        assert (rec.provider.distribution, rec.provider.version) == ("polarinterp-template",
                                                                     "0.1.0")
    assert stage.backend_kind == "lp"


def test_plugins_command_lists_it(installed, capsys) -> None:
    import argparse

    from polarinterp.cli import plugins as cli_plugins

    parser = argparse.ArgumentParser()
    cli_plugins.register(parser.add_subparsers())
    args = parser.parse_args(["plugins", "--json"])
    assert args.func(args) == 0
    rows = json.loads(capsys.readouterr().out)
    row = next(r for r in rows if r["name"] == "template-transport")
    assert row["type"] == "stage" and row["kind"] == "matcher" and row["available"]
    assert row["provider"]["distribution"] == "polarinterp-template"
    assert any(r["name"] == "scipy-linprog" and r["kind"] == "lp" for r in rows)


def test_yaml_selects_the_template_and_it_runs(installed, tmp_path) -> None:
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(CONFIG))
    pm = get_plugin_manager()
    resolved = resolve(load_config(path), pm)
    matcher = resolved.stages["matcher"]
    assert (matcher.name, matcher.backend.name) == ("template-transport", "scipy-linprog")
    assert matcher.options == {"integral": False, "integrality_tolerance": 1e-7}
    assert matcher.provider.distribution == "polarinterp-template"
    assert any(p.distribution == "polarinterp-template" for p in resolved.plugins)
    assert resolved.to_run_config().plugins == ["polarinterp-template"]
    stage = assemble(resolved.choices, pm).stages["matcher"]
    case = transport_case(seed=5)
    result = stage.match(matching_problem(case))
    assert np.array_equal(result.plan.sum(1), case.q0)
    assert result.solver == "scipy-linprog"


def test_config_needing_the_template_fails_without_it(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(AUTOLOAD_ENV, "1")
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(CONFIG))
    with pytest.raises(ConfigValidationError) as err:
        resolve(load_config(path), get_plugin_manager())
    text = str(err.value)
    assert "plugins[0]: plugin 'polarinterp-template' is not installed" in text
    assert "stages.matcher.name: unknown matcher 'template-transport'" in text


def test_template_own_tests_pass() -> None:
    env = dict(os.environ, PYTHONPATH=str(TEMPLATE / "src"))
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(TEMPLATE / "tests")],
        capture_output=True, text=True, env=env, cwd=TEMPLATE, timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "4 passed" in proc.stdout
