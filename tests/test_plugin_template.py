"""The third-party template: the scaffold's own output, discovered through its entry point,
listed, selected by YAML, run end to end, and passing its own kit-based tests.

``examples/plugin-template`` is what ``polarinterp new-plugin polarinterp-template --stage
matcher --backend lp`` writes (compared file by file, so the two cannot drift). It is
"installed" hermetically: its ``src/`` goes on ``sys.path`` and a ``*.dist-info`` built
from its own ``pyproject.toml`` declares the entry point, which is all
:mod:`importlib.metadata` needs (no pip, no network, no build).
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
from polarinterp.hookspecs import API_VERSION
from polarinterp.registry import AUTOLOAD_ENV, ENTRY_POINT_GROUP, get_plugin_manager
from polarinterp.run import assemble, run_config
from polarinterp.scaffold import PluginSpec, plan_plugin
from polarinterp.testing import matching_problem, transport_case
from polarinterp.testing.doubles import write_fake_distribution

pytest.importorskip("polarinterp.backends")

REPO = Path(__file__).resolve().parents[1]
TEMPLATE = REPO / "examples" / "plugin-template"
API = "{}.{}".format(*API_VERSION)  # what the scaffold declares
PROJECT = tomllib.loads((TEMPLATE / "pyproject.toml").read_text())["project"]
SPEC = PluginSpec("polarinterp-template", stage="matcher", backend="lp")

CONFIG = {
    "mesh": "icosphere",
    "N": 1,
    "frames": 4,
    "keyframes": [{"design": {"method": "smoothest"}}, {"design": {"method": "smoothest"}}],
    "plugins": ["polarinterp-template"],
    "stages": {"matcher": {"name": "template", "backend": "template",
                           "options": {"integrality_tolerance": 1e-7}}},
}


def _install(site: Path) -> Path:
    eps = PROJECT["entry-points"][ENTRY_POINT_GROUP]
    return write_fake_distribution(site, PROJECT["name"], PROJECT["version"], eps)


@pytest.fixture
def installed(tmp_path, monkeypatch) -> Path:
    """The template visible to importlib.metadata, as if pip-installed."""
    info = _install(tmp_path / "site")
    monkeypatch.syspath_prepend(str(TEMPLATE / "src"))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    return info


def test_the_template_is_the_scaffolds_output() -> None:
    planned = plan_plugin(SPEC)
    on_disk = {
        str(p.relative_to(TEMPLATE)): p.read_text(encoding="utf-8")
        for p in TEMPLATE.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and ".egg-info" not in str(p)
        and not any(part.startswith(".") for part in p.relative_to(TEMPLATE).parts)
    }
    assert sorted(on_disk) == sorted(planned), "regenerate: polarinterp new-plugin " \
        "polarinterp-template --stage matcher --backend lp --dir examples/plugin-template --force"
    for rel, text in planned.items():
        assert on_disk[rel] == text, f"examples/plugin-template/{rel} differs from the scaffold"


def test_template_declares_an_entry_point_and_the_api() -> None:
    assert PROJECT["entry-points"][ENTRY_POINT_GROUP] == {"template": "polarinterp_template.plugin"}
    assert any(dep.startswith("polarinterp") for dep in PROJECT["dependencies"])
    text = (TEMPLATE / "src" / "polarinterp_template" / "plugin.py").read_text()
    assert f'POLARINTERP_API = "{API}"' in text


def test_registry_discovers_the_template(installed) -> None:
    pm = get_plugin_manager()
    assert pm.failed == {}
    backend = pm.backend("lp", "template")
    stage = pm.stage("matcher", "template")
    for rec in (backend, stage):
        assert rec.provider is not None and not rec.provider.builtin
        assert (rec.provider.distribution, rec.provider.version) == ("polarinterp-template",
                                                                     "0.1.0")
    assert stage.backend_kind == "lp"
    assert (stage.label, backend.label) == ("matcher 'template'", "lp backend 'template'")
    assert pm.api_of("template") == API


def test_plugins_command_lists_it(installed, capsys) -> None:
    import argparse

    from polarinterp.cli import plugins as cli_plugins

    parser = argparse.ArgumentParser()
    cli_plugins.register(parser.add_subparsers())
    args = parser.parse_args(["plugins", "--json"])
    assert args.func(args) == 0
    rows = json.loads(capsys.readouterr().out)
    row = next(r for r in rows if r["name"] == "template" and r["kind"] == "matcher")
    assert row["type"] == "stage" and row["available"] and row["api"] == API
    assert row["provider"]["distribution"] == "polarinterp-template"
    assert row["code"] == "polarinterp_template.stage:TemplateMatcher"
    opts = {o["name"]: o for o in row["options"]}
    assert opts["integrality_tolerance"]["description"].startswith("Largest distance")
    assert any(r["name"] == "template" and r["kind"] == "lp" for r in rows)


def test_yaml_selects_the_template_and_it_runs(installed, tmp_path) -> None:
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(CONFIG))
    pm = get_plugin_manager()
    resolved = resolve(load_config(path), pm)
    matcher = resolved.stages["matcher"]
    assert (matcher.name, matcher.backend.name) == ("template", "template")
    assert matcher.options == {"integral": False, "integrality_tolerance": 1e-7}
    assert matcher.provider.distribution == "polarinterp-template"
    assert any(p.distribution == "polarinterp-template" for p in resolved.plugins)
    assert resolved.to_run_config().plugins == ["polarinterp-template"]
    stage = assemble(resolved.choices, pm).stages["matcher"]
    case = transport_case(seed=5)
    result = stage.match(matching_problem(case))
    assert np.array_equal(result.plan.sum(1), case.q0)
    assert result.solver == "template"
    res = run_config(resolved, pm=pm)  # end to end
    assert res.metrics["singularities_match"]
    assert res.usage.uses("matcher") == [
        {"kind": "lp", "name": "template", "calls": {"solve": 1}}]


def test_config_needing_the_template_fails_without_it(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(AUTOLOAD_ENV, "1")
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(CONFIG))
    with pytest.raises(ConfigValidationError) as err:
        resolve(load_config(path), get_plugin_manager())
    text = str(err.value)
    assert ("plugins[0]: plugin 'polarinterp-template' is not loaded: third-party plugins are "
            f"off ({AUTOLOAD_ENV} is set)") in text
    assert "stages.matcher.name: unknown matcher 'template'" in text


def test_template_own_tests_pass(tmp_path) -> None:
    """Its kit-based tests, and polarinterp's pytest plugin on its entry point."""
    _install(tmp_path / "site")
    path = os.pathsep.join([str(TEMPLATE / "src"), str(tmp_path / "site")])
    env = dict(os.environ, PYTHONPATH=path)
    env.pop(AUTOLOAD_ENV, None)
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rA"],
        capture_output=True, text=True, env=env, cwd=TEMPLATE, timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "4 passed" in proc.stdout
    assert "polarinterp[polarinterp-template:template]" in proc.stdout
