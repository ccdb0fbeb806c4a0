"""Third-party plugins are isolated: bad hooks, bad plugin APIs and failures never break the
others; failures are shown with their reason; every message follows one naming rule.

Plugins are "installed" as fake distributions (a ``*.dist-info`` on ``sys.path``), so the
registry finds them through :mod:`importlib.metadata` exactly as pip-installed ones.
"""

from __future__ import annotations

import argparse
import json
import re
import warnings
from pathlib import Path

import pytest
import yaml

from polarinterp import hookspecs
from polarinterp.cli import plugins as cli_plugins
from polarinterp.cli import validate as cli_validate
from polarinterp.config import ConfigValidationError, resolve_choices
from polarinterp.registry import AUTOLOAD_ENV, DISABLE_ENV, PluginLoadWarning, get_plugin_manager
from polarinterp.testing.doubles import write_fake_distribution

REPO = Path(__file__).resolve().parents[1]

GOOD_PLUGIN = '''
from polarinterp import hookimpl
from polarinterp.records import BackendRecord
POLARINTERP_API = {api!r}

@hookimpl
def polarinterp_register_backends():
    return [BackendRecord(name={name!r}, kind="lp", factory=dict, capabilities={{"lp"}})]
'''

TYPO_PLUGIN = '''
from polarinterp import hookimpl
from polarinterp.records import BackendRecord

@hookimpl
def polarinterp_register_backend():
    return [BackendRecord(name="from-typo", kind="lp", factory=dict)]
'''

CONFIG = {
    "mesh": "disk",
    "N": 1,
    "frames": 4,
    "keyframes": [{"design": {"method": "smoothest"}}, {"design": {"method": "smoothest"}}],
}


def _install(root: Path, dist: str, ep: str, module: str, source: str,
             version: str = "1.0") -> None:
    write_fake_distribution(root, dist, version, {ep: module}, {f"{module}.py": source})


@pytest.fixture
def site(tmp_path, monkeypatch) -> Path:
    """A site directory on sys.path with a good plugin and one with a misspelt hook."""
    root = tmp_path / "site"
    _install(root, "good-dist", "good", "good_iso_mod",
             GOOD_PLUGIN.format(api="1", name="good-lp"))
    _install(root, "typo-dist", "typo", "typo_iso_mod", TYPO_PLUGIN, version="0.2")
    monkeypatch.syspath_prepend(str(root))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    monkeypatch.delenv(DISABLE_ENV, raising=False)
    return root


def _cli(module, argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="polarinterp")
    module.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return int(args.func(args))


def _pm():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginLoadWarning)
        return get_plugin_manager()


# -- 1. a misspelt hook is isolated ---------------------------------------------------------
def test_a_misspelt_hook_does_not_break_the_others(site) -> None:
    with pytest.warns(PluginLoadWarning) as caught:
        pm = get_plugin_manager()
    [message] = [str(w.message) for w in caught]
    assert message == (
        "typo-dist 0.2 (entry point 'typo') was refused: unknown hook "
        "'polarinterp_register_backend' (did you mean 'polarinterp_register_backends'?); "
        "it is ignored unless a config needs it"
    )
    assert pm.backend("lp", "good-lp").provider.distribution == "good-dist"
    assert "from-typo" not in [r.name for r in pm.backends("lp")]
    assert pm.failed["typo"].phase == "hooks"
    assert pm.failure("typo-dist") is pm.failed["typo"]


def test_validate_still_works_and_a_config_needing_it_fails(site, tmp_path, capsys) -> None:
    ok = tmp_path / "ok.yaml"
    ok.write_text(yaml.safe_dump(CONFIG))
    needs = tmp_path / "needs.yaml"
    needs.write_text(yaml.safe_dump(dict(CONFIG, plugins=["typo-dist"])))
    assert _cli(cli_validate, ["validate", str(ok)]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "typo-dist 0.2 (entry point 'typo') was refused" in err
    assert _cli(cli_validate, ["validate", str(needs)]) == 2
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith(f"{needs}: plugins[0]: typo-dist 0.2 (entry point 'typo') was "
                           "refused: unknown hook 'polarinterp_register_backend'")


def test_disable_by_distribution_name(site, monkeypatch) -> None:
    monkeypatch.setenv(DISABLE_ENV, "typo-dist")
    with warnings.catch_warnings():
        warnings.simplefilter("error", PluginLoadWarning)  # the typo is never loaded
        pm = get_plugin_manager()
    assert pm.failed == {}
    assert pm.backend("lp", "good-lp")


# -- 6. failures are shown with their reason --------------------------------------------------
def test_plugins_failed_table_and_json_show_the_reason(site, capsys) -> None:
    assert _cli(cli_plugins, ["plugins", "--type", "failed"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[-1] == "REASON"
    assert len(lines) == 2
    row = lines[1]
    assert row.split()[:5] == ["failed", "-", "typo", "-", "failed"]
    assert "typo-dist 0.2" in row and "typo_iso_mod" in row
    assert row.endswith("hooks: unknown hook 'polarinterp_register_backend' (did you mean "
                        "'polarinterp_register_backends'?)")
    assert _cli(cli_plugins, ["plugins", "--json", "--type", "failed"]) == 0
    [js] = json.loads(capsys.readouterr().out)
    assert js["phase"] == "hooks"
    assert js["provider"]["distribution"] == "typo-dist"
    assert js["provider"]["entry_point"] == "typo = typo_iso_mod"
    assert js["reason"].startswith("typo-dist 0.2 (entry point 'typo') was refused: unknown hook")
    assert js["error"].startswith("unknown hook 'polarinterp_register_backend'")


def test_plugins_check_exits_1_when_a_plugin_failed(site, capsys) -> None:
    assert _cli(cli_plugins, ["plugins", "--check", "--type", "backend"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err == ["polarinterp: error: typo-dist 0.2 (entry point 'typo') was refused: unknown "
                   "hook 'polarinterp_register_backend' (did you mean "
                   "'polarinterp_register_backends'?)"]


def test_plugins_check_exits_0_when_all_is_well(monkeypatch, capsys) -> None:
    monkeypatch.setenv(AUTOLOAD_ENV, "1")
    assert _cli(cli_plugins, ["plugins", "--check", "--type", "mesh"]) == 0


# -- 8. the plugin API version ----------------------------------------------------------------
@pytest.mark.parametrize(("declared", "ok"), [
    ("1", True), ("1.0", True), (1, True), ((1, 0), True),
    ("2", False), ("0.9", False), (f"1.{hookspecs.API_VERSION[1] + 1}", False),
    ("one", False), (True, False),
])
def test_api_compatibility_rule(declared, ok) -> None:
    assert (hookspecs.api_incompatibility(declared) is None) is ok


def test_an_incompatible_plugin_api_is_refused_in_one_line(tmp_path, monkeypatch) -> None:
    root = tmp_path / "site"
    _install(root, "future-dist", "future", "future_iso_mod",
             GOOD_PLUGIN.format(api="2.0", name="future-lp"), version="3.1")
    _install(root, "current-dist", "current", "current_iso_mod",
             GOOD_PLUGIN.format(api="1.0", name="current-lp"))
    monkeypatch.syspath_prepend(str(root))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    with pytest.warns(PluginLoadWarning) as caught:
        pm = get_plugin_manager()
    [message] = [str(w.message) for w in caught]
    have = "{}.{}".format(*hookspecs.API_VERSION)
    assert message == (
        "future-dist 3.1 (entry point 'future') was refused: it needs plugin API 2.0 "
        f"(POLARINTERP_API = '2.0') but this polarinterp provides plugin API {have}; "
        "it is ignored unless a config needs it"
    )
    assert pm.failed["future"].phase == "api"
    assert pm.backend("lp", "current-lp")
    rows = {r["name"]: r for r in pm.describe()}
    assert rows["current-lp"]["api"] == "1.0"
    assert rows["highs-lp"]["api"] is None  # built-ins are the API; they declare nothing
    with pytest.raises(ConfigValidationError, match=r"plugins\[0\]: future-dist 3\.1"):
        resolve_choices(pm=pm, plugins=["future-dist"])


# -- 7. one naming rule -----------------------------------------------------------------------
def test_messages_name_stages_and_backends_by_the_rule(monkeypatch) -> None:
    monkeypatch.setenv(AUTOLOAD_ENV, "1")
    pm = _pm()
    with pytest.raises(ConfigValidationError) as err:
        resolve_choices({"matcher": "lpp"}, {"lp": "higs-lp"}, pm)
    text = str(err.value)
    assert "stages.matcher.name: unknown matcher 'lpp'" in text
    assert "backends.lp.name: unknown lp backend 'higs-lp'" in text
    with pytest.raises(ConfigValidationError) as err:
        resolve_choices({"matcher": {"name": "milp", "backend": "highs-lp"}}, None, pm)
    assert ("stages.matcher.backend: lp backend 'highs-lp' lacks capability 'milp' required "
            "by matcher 'milp'") in str(err.value)
    # a matcher and a backend kind of the same name are told apart
    assert pm.stage("matcher", "lp").label == "matcher 'lp'"
    assert pm.backend("lp", "highs-lp").label == "lp backend 'highs-lp'"


def test_no_message_uses_another_naming_style() -> None:
    """Source scan: stage implementations are never "<stage> implementation 'x'" or
    "stage 'matcher' implementation", backends never "lp (name)" or "backend 'x'" without
    their kind, in any f-string of the package."""
    bad = [
        re.compile(r"f\"[^\"]*implementation '\{"),
        re.compile(r"f\"[^\"]*\b(poisson|lp|sdp|geodesic)( solve)? \(\{"),
        re.compile(r"f\"[^\"]*stage '\{[^}]+\}' implementation"),
    ]
    offenders = []
    for base in ("polarinterp", "plugins", "backends"):
        for path in (REPO / base).rglob("*.py"):
            for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if any(p.search(line) for p in bad):
                    offenders.append(f"{path.relative_to(REPO)}:{i}: {line.strip()}")
    assert not offenders, "\n".join(offenders)
