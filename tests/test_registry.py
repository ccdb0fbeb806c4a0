"""The plugin registry: per-run managers, built-ins, entry points, failures, duplicates."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from typing import Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field

from polarinterp import __version__
from polarinterp.errors import BackendUnavailableError, PluginError
from polarinterp.hookspecs import hookimpl
from polarinterp.records import (
    BACKEND_KINDS,
    BackendRecord,
    NoOptions,
    StageContext,
    StageRecord,
    lazy,
)
from polarinterp.registry import (
    AUTOLOAD_ENV,
    DISABLE_ENV,
    PluginLoadWarning,
    choose_one_of,
    get_plugin_manager,
)
from polarinterp.testing.doubles import (
    MISSING_MODULE,
    DoubleBackend,
    DoublesPlugin,
    write_fake_distribution,
)

catalog = pytest.importorskip("polarinterp.backends")


def _rec(name: str, kind: str = "lp", **kw: object) -> BackendRecord:
    return BackendRecord(name=name, kind=kind, factory=lambda o: DoubleBackend(name, kind, o),
                         **kw)


class _Plugin:
    """A plugin object registering the given backend records."""

    def __init__(self, *records: BackendRecord) -> None:
        self.records = records

    @hookimpl
    def polarinterp_register_backends(self) -> tuple[BackendRecord, ...]:
        return self.records


def test_managers_are_per_run() -> None:
    a = get_plugin_manager(autoload=False)
    b = get_plugin_manager(autoload=False)
    assert a is not b
    a.register_plugin(_Plugin(_rec("only-in-a")), name="extra")
    assert any(r.name == "only-in-a" for r in a.backends("lp"))
    assert not any(r.name == "only-in-a" for r in b.backends("lp"))


def test_builtins_register_exactly_the_catalog() -> None:
    pm = get_plugin_manager(autoload=False)
    assert pm.failed == {}
    for kind in BACKEND_KINDS:
        expected = [cls.name for cls in catalog.BUILTIN_BACKENDS if cls.kind == kind]
        assert [r.name for r in pm.backends(kind)] == expected
    rec = pm.backends()[0]
    assert rec.provider is not None and rec.provider.builtin
    assert (rec.provider.distribution, rec.provider.version) == ("polarinterp", __version__)
    milp = pm.backend("lp", "highs-milp")
    assert "milp" in milp.capabilities


def test_same_name_in_different_kinds_is_allowed() -> None:
    pm = get_plugin_manager(autoload=False)
    assert pm.backend("lp", "cvxpy").kind == "lp"
    assert pm.backend("sdp", "cvxpy").kind == "sdp"


def test_hookimpl_exported_lazily() -> None:
    import polarinterp
    from polarinterp import hookimpl as exported

    assert exported is hookimpl
    code = "import sys, polarinterp; print('pluggy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    with pytest.raises(AttributeError):
        polarinterp.no_such_thing  # noqa: B018


def test_unknown_names_suggest() -> None:
    pm = get_plugin_manager(autoload=False)
    with pytest.raises(PluginError) as err:
        pm.backend("lp", "higs")
    msg = str(err.value)
    assert "unknown lp backend 'higs'" in msg
    assert "choose one of: cvxpy, highs-ipm, highs-lp, highs-milp" in msg
    assert "(did you mean 'highs-lp'?)" in msg
    with pytest.raises(PluginError, match=r"unknown stage 'matchr'.*did you mean 'matcher'"):
        pm.stage("matchr", "x")
    assert choose_one_of("zzz", []) == "none is registered"


def test_a_name_two_plugins_give_is_unusable_and_nothing_else_is() -> None:
    """Isolation: the clash makes that one name an error naming both providers; the
    plugins' other records, and every built-in, still work."""
    with pytest.warns(PluginLoadWarning, match=r"lp backend 'dup' is provided twice"):
        pm = get_plugin_manager(
            autoload=False, plugins=[("first", _Plugin(_rec("dup"), _rec("only-first"))),
                                     ("second", _Plugin(_rec("dup")))]
        )  # fmt: skip
        names = [r.name for r in pm.backends("lp")]
    assert "dup" not in names and "only-first" in names and "highs-lp" in names
    with pytest.raises(PluginError) as err:
        pm.backend("lp", "dup")
    msg = str(err.value)
    assert "'dup'" in msg and "plugin 'first'" in msg and "plugin 'second'" in msg
    assert f"{DISABLE_ENV}=second" in msg
    (conflict,) = pm.conflicts()
    assert (conflict.kind, conflict.name, str(conflict)) == ("lp", "dup", msg)
    rows = [r for r in pm.describe() if r["type"] == "failed"]
    assert [(r["kind"], r["name"], r["phase"], r["reason"]) for r in rows] == [
        ("lp", "dup", "conflict", msg)]


def test_a_plugin_reusing_a_builtin_name_breaks_only_that_name() -> None:
    with pytest.warns(PluginLoadWarning):
        pm = get_plugin_manager(autoload=False, plugins=[("mine", _Plugin(_rec("highs-lp")))])
        pm.backends()
    with pytest.raises(PluginError, match=r"polarinterp 0\.1\.0 \(built-in\).*plugin 'mine'"):
        pm.backend("lp", "highs-lp")
    assert pm.backend("lp", "highs-milp").provider.builtin  # the other built-ins work
    assert pm.stage("matcher", "lp").name == "lp"
    # the same name in two stages (or kinds) is no clash
    pm = get_plugin_manager(autoload=False, plugins=[("mine", _Plugin(_rec("highs-lp", "sdp")))])
    assert pm.backend("sdp", "highs-lp").provider.plugin == "mine" and not pm.conflicts()


def test_two_builtins_of_one_name_are_a_bug_raised_at_once() -> None:
    from polarinterp.records import Provider

    pm = get_plugin_manager(builtins=False, autoload=False)
    for name in ("a", "b"):
        pm.register_plugin(_Plugin(_rec("dup")), name=name, provider=Provider(
            plugin=name, distribution="polarinterp", version=__version__, builtin=True))
    with pytest.raises(PluginError, match="'dup' is provided twice"):
        pm.backends()


def test_entry_point_plugins_load_with_provider(tmp_path, monkeypatch) -> None:
    plugin_src = (
        "from polarinterp import hookimpl\n"
        "from polarinterp.records import BackendRecord\n"
        "@hookimpl\n"
        "def polarinterp_register_backends():\n"
        "    return [BackendRecord(name='ep-lp', kind='lp', factory=dict)]\n"
    )
    write_fake_distribution(tmp_path, "ep-dist", "1.2.3", {"eplugin": "ep_mod"},
                            {"ep_mod.py": plugin_src})
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    pm = get_plugin_manager()
    rec = pm.backend("lp", "ep-lp")
    assert rec.provider is not None
    assert (rec.provider.distribution, rec.provider.version) == ("ep-dist", "1.2.3")
    assert rec.provider.entry_point == "eplugin = ep_mod"
    assert "ep-dist 1.2.3" in str(rec.provider)
    # the switch turns autoloading off; the disable list skips one plugin
    monkeypatch.setenv(AUTOLOAD_ENV, "1")
    assert not any(r.name == "ep-lp" for r in get_plugin_manager().backends())
    monkeypatch.delenv(AUTOLOAD_ENV)
    monkeypatch.setenv(DISABLE_ENV, "other, eplugin")
    assert not any(r.name == "ep-lp" for r in get_plugin_manager().backends())


def test_duplicate_entry_point_names_load_neither_and_name_both(tmp_path, monkeypatch) -> None:
    src = ("from polarinterp import hookimpl\n"
           "from polarinterp.records import BackendRecord\n"
           "@hookimpl\n"
           "def polarinterp_register_backends():\n"
           "    return [BackendRecord(name='{name}', kind='lp', factory=dict)]\n")  # fmt: skip
    write_fake_distribution(tmp_path / "a", "dist-a", "1.0", {"same": "mod_a"},
                            {"mod_a.py": src.format(name="from-a")})
    write_fake_distribution(tmp_path / "b", "dist-b", "2.0", {"same": "mod_b"},
                            {"mod_b.py": src.format(name="from-b")})
    write_fake_distribution(tmp_path / "c", "dist-c", "3.0", {"other": "mod_c"},
                            {"mod_c.py": src.format(name="from-c")})
    for d in "abc":
        monkeypatch.syspath_prepend(str(tmp_path / d))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    monkeypatch.delenv(DISABLE_ENV, raising=False)
    with pytest.warns(PluginLoadWarning, match="declared twice"):
        pm = get_plugin_manager(autoload=True)
    names = {r.name for r in pm.backends("lp")}
    assert "from-c" in names and not names & {"from-a", "from-b"}  # neither loaded
    failure = pm.failed["same"]
    assert failure.phase == "conflict"
    msg = str(failure)
    assert "dist-a 1.0" in msg and "dist-b 2.0" in msg and "'same'" in msg
    # a config asking for either distribution is told of the clash, not "not installed"
    from polarinterp.config import ConfigValidationError, parse_config, resolve

    for dist in ("dist-a", "dist-b"):
        cfg = parse_config({"mesh": "icosphere", "N": 4, "frames": 2, "plugins": [dist],
                            "keyframes": [{"design": {"method": "smoothest"}}] * 2},
                           source="c.yaml")  # fmt: skip
        with pytest.raises(ConfigValidationError) as err:
            resolve(cfg, pm)
        assert f"c.yaml: plugins[0]: {msg}\n" in str(err.value) + "\n"  # its own remedy
    # the way out the message gives: disable one distribution, the other loads
    monkeypatch.setenv(DISABLE_ENV, msg.rsplit("=", 1)[1].split(";")[0])
    pm = get_plugin_manager(autoload=True)
    assert "same" not in pm.failed
    assert len(names ^ {r.name for r in pm.backends("lp")}) == 1  # one of from-a / from-b


def test_commands_work_beside_a_plugin_reusing_a_builtin_name(tmp_path) -> None:
    """A third-party poisson backend 'cg': `plugins --check` fails naming both, a config
    asking for 'cg' is refused in one line, every other command works."""
    import os

    write_fake_distribution(tmp_path, "polarinterp-cg", "0.1", {"cg": "cg_clash_mod"}, {
        "cg_clash_mod.py": "from polarinterp import hookimpl\n"
                           "from polarinterp.records import BackendRecord\n"
                           "@hookimpl\ndef polarinterp_register_backends():\n"
                           "    return [BackendRecord(name='cg', kind='poisson', factory=dict)]\n"})
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    env.pop(AUTOLOAD_ENV, None)
    env.pop(DISABLE_ENV, None)
    cfg = tmp_path / "cg.yaml"
    cfg.write_text("mesh: icosphere:2\nN: 4\nframes: 4\nkeyframes:\n"
                   "  - design: {method: smoothest}\n  - design: {method: smoothest}\n"
                   "backends: {poisson: cg}\n")

    def cli(*words: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "polarinterp", *words], capture_output=True,
                              text=True, env=env, cwd=tmp_path, timeout=300)  # fmt: skip

    clash = ("poisson backend 'cg' is provided twice: by polarinterp " + __version__
             + " (built-in) and by polarinterp-cg 0.1 (entry point 'cg'); uninstall one, or "
             "disable one with POLARINTERP_DISABLE_PLUGINS=polarinterp-cg")  # fmt: skip
    p = cli("plugins", "--check")
    assert p.returncode == 1 and p.stderr == f"polarinterp: error: {clash}\n", p.stderr
    assert "conflict" in p.stdout
    p = cli("validate", str(cfg))
    assert p.returncode == 2 and p.stderr.splitlines()[-1] == f"{cfg}: backends.poisson.name: " \
        f"{clash}", p.stderr  # the error line itself names the clash, not 'unknown'
    assert "Traceback" not in p.stderr
    p = cli("run", "--example", "-o", str(tmp_path / "out"), "-q")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "out" / "field.npz").is_file()
    assert p.stderr.count("\n") == 1 and clash in p.stderr  # the one warning line
    env[DISABLE_ENV] = "polarinterp-cg"  # the way out the message gives
    p = cli("plugins", "--check")
    assert p.returncode == 0 and p.stderr == "", p.stderr


def test_broken_plugin_warns_and_is_recorded(tmp_path, monkeypatch) -> None:
    write_fake_distribution(tmp_path, "broken-dist", "0.9", {"broken": "broken_mod"},
                            {"broken_mod.py": "import polarinterp_no_such_dependency\n"})
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.warns(PluginLoadWarning, match=r"broken-dist 0\.9 \(entry point 'broken'\) "
                      r"failed to import: ModuleNotFoundError"):
        pm = get_plugin_manager(autoload=True)
    assert "broken" in pm.failed
    failure = pm.failed["broken"]
    assert (failure.distribution, failure.phase) == ("broken-dist", "import")
    assert failure.entry_point == "broken = broken_mod"
    assert pm.failure("broken-dist") is failure  # found by distribution name too
    # the rest still works, and unknown names mention the failure
    assert pm.backend("lp", "highs-lp").name == "highs-lp"
    with pytest.raises(PluginError, match=r"note: broken-dist 0\.9 \(entry point 'broken'\) "
                       r"failed to import"):
        pm.stage("matcher", "from-broken")


def test_third_party_hook_that_raises_is_a_failed_plugin() -> None:
    class Raising:
        @hookimpl
        def polarinterp_register_backends(self) -> list[BackendRecord]:
            raise RuntimeError("boom")

    pm = get_plugin_manager(autoload=False, plugins=[("raising", Raising())])
    with pytest.warns(PluginLoadWarning, match="boom"):
        names = [r.name for r in pm.backends("lp")]
    assert "highs-lp" in names
    failure = pm.failed["raising"]
    assert re.fullmatch(r"polarinterp_register_backends raised RuntimeError: boom "
                        r"\(at tests/test_registry.py:\d+\)", failure.error), failure.error
    assert failure.phase == "registration"
    assert str(failure) == f"plugin 'raising' failed to register: {failure.error}"


def test_a_plugin_failing_in_one_hook_contributes_nothing() -> None:
    class Half:
        @hookimpl
        def polarinterp_register_backends(self) -> list[BackendRecord]:
            return [_rec("half-backend")]

        @hookimpl
        def polarinterp_register_stages(self) -> list[StageRecord]:
            raise RuntimeError("stages broken")

    pm = get_plugin_manager(autoload=False, plugins=[("half", Half())])
    assert "half-backend" in [r.name for r in pm.backends("lp")]  # collected first
    with pytest.warns(PluginLoadWarning, match="stages broken"):
        pm.stages()
    assert "half" in pm.failed and not pm.has_plugin("half")
    assert "half-backend" not in [r.name for r in pm.backends("lp")]


def test_wrong_record_type_is_a_failure() -> None:
    class Wrong:
        @hookimpl
        def polarinterp_register_backends(self) -> list[str]:
            return ["not a record"]

    pm = get_plugin_manager(builtins=False, autoload=False, plugins=[("wrong", Wrong())])
    with pytest.warns(PluginLoadWarning, match="expected BackendRecord"):
        assert pm.backends() == ()


def test_misspelt_hook_is_a_failed_plugin_with_a_suggestion() -> None:
    class Typo:
        @hookimpl
        def polarinterp_register_backend(self) -> list[BackendRecord]:
            return [_rec("from-typo")]

    with pytest.warns(PluginLoadWarning, match=r"plugin 'typo' was refused: unknown hook "
                      r"'polarinterp_register_backend' \(did you mean "
                      r"'polarinterp_register_backends'\?\)"):
        pm = get_plugin_manager(autoload=False, plugins=[("typo", Typo())])
    assert pm.failed["typo"].phase == "hooks"
    assert not pm.has_plugin("typo")
    assert "highs-lp" in [r.name for r in pm.backends("lp")]


def test_builtin_with_an_unknown_hook_is_an_error(monkeypatch) -> None:
    import types

    mod = types.ModuleType("polarinterp_fake_builtin")

    @hookimpl
    def polarinterp_register_stage() -> list:
        return []

    mod.polarinterp_register_stage = polarinterp_register_stage
    monkeypatch.setitem(sys.modules, "polarinterp_fake_builtin", mod)
    with pytest.raises(PluginError, match=r"polarinterp 0\.1\.0 \(built-in\): unknown hook "
                       r"'polarinterp_register_stage'"):
        get_plugin_manager(builtins=["polarinterp_fake_builtin"], autoload=False)


def test_unmarked_hook_function_and_empty_plugins_are_refused() -> None:
    class Unmarked:
        def polarinterp_register_backends(self) -> list[BackendRecord]:
            return [_rec("never")]

    class Empty:
        pass

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pm = get_plugin_manager(autoload=False, plugins=[("unmarked", Unmarked()),
                                                         ("empty", Empty())])
    assert len(caught) == 2
    assert "'polarinterp_register_backends' not marked @polarinterp.hookimpl" in (
        pm.failed["unmarked"].error)
    assert "implements no hook" in pm.failed["empty"].error
    assert "never" not in [r.name for r in pm.backends("lp")]


def test_hook_with_an_argument_the_spec_lacks_is_refused() -> None:
    class BadArgs:
        @hookimpl
        def polarinterp_before_stage(self, stage: str, nmae: str) -> None:
            pass

    with pytest.warns(PluginLoadWarning, match="nmae"):
        pm = get_plugin_manager(autoload=False, plugins=[("badargs", BadArgs())])
    assert pm.failed["badargs"].phase == "hooks"


def test_same_plugin_twice_is_an_error() -> None:
    plugin = _Plugin()
    with pytest.raises(PluginError, match="registered twice"):
        get_plugin_manager(autoload=False, plugins=[("x", plugin), ("y", plugin)])


def test_record_validation() -> None:
    class Loose(BaseModel):
        tol: float = 1.0

    with pytest.raises(PluginError, match="must forbid unknown keys"):
        _rec("loose", options_model=Loose)
    with pytest.raises(PluginError, match="kind 'qp'"):
        _rec("x", kind="qp")
    with pytest.raises(PluginError, match="name 'Bad Name'"):
        _rec("Bad Name")
    with pytest.raises(PluginError, match=r"stage .matchr. must be one of"):
        StageRecord(name="x", stage="matchr", factory=dict)
    with pytest.raises(PluginError, match="required_capabilities given but no backend_kind"):
        StageRecord(name="x", stage="matcher", factory=dict, required_capabilities={"milp"})
    rec = _rec("caps", capabilities=["a", "b"], requires="numpy")
    assert rec.capabilities == frozenset({"a", "b"}) and rec.requires == ("numpy",)


def test_availability_is_checked_without_importing(tmp_path, monkeypatch) -> None:
    (tmp_path / "polarinterp_probe_module.py").write_text("raise RuntimeError('imported!')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    rec = _rec("probe", requires=("polarinterp_probe_module",))
    assert rec.available()
    assert "polarinterp_probe_module" not in sys.modules
    missing = _rec("gone", requires=(MISSING_MODULE, "numpy"), extra="fast")
    assert missing.missing_modules() == (MISSING_MODULE,)
    assert not missing.available()
    assert missing.install_hint() == "pip install 'polarinterp[fast]'"
    assert MISSING_MODULE in missing.unavailable_reason()
    with pytest.raises(BackendUnavailableError, match=f"{MISSING_MODULE}.*polarinterp\\[fast\\]"):
        missing.create()
    assert _rec("pkg", requires=(MISSING_MODULE,), extra="somepkg").install_hint() == (
        "pip install somepkg"
    )


def test_catalog_availability_agrees_with_classes() -> None:
    pm = get_plugin_manager(autoload=False)
    for cls in catalog.BUILTIN_BACKENDS:
        rec = pm.backend(cls.kind, cls.name)
        assert rec.available() == cls.available()
        assert rec.missing_modules() == cls.missing_modules()


def test_defaults_priority_capabilities_availability() -> None:
    pm = get_plugin_manager(builtins=False, autoload=False, plugins=[
        _Plugin(
            _rec("first", capabilities={"lp"}),
            _rec("second", capabilities={"lp", "milp"}),
            _rec("preferred", capabilities={"lp"}, priority=5),
            _rec("best-but-missing", capabilities={"lp", "milp"}, priority=9,
                 requires=(MISSING_MODULE,)),
        )
    ])
    assert pm.default_backend("lp").name == "preferred"
    assert pm.default_backend("lp", {"milp"}).name == "second"
    assert pm.default_backend("lp", {"exact"}) is None
    assert pm.default_backend("sdp") is None
    builtin = get_plugin_manager(autoload=False)
    first_lp = next(c.name for c in catalog.BUILTIN_BACKENDS if c.kind == "lp" and c.available())
    assert builtin.default_backend("lp").name == first_lp


def test_lazy_factory_imports_on_call() -> None:
    f = lazy("polarinterp.testing.doubles:DoubleBackend")
    b = f("n", "lp", NoOptions())
    assert isinstance(b, DoubleBackend) and b.name == "n"
    with pytest.raises(PluginError, match="cannot load its factory"):
        lazy("polarinterp.testing.doubles:Nope")()
    with pytest.raises(PluginError, match="must look like"):
        lazy("no_colon")


def test_a_lazy_target_that_does_not_exist_is_named_by_create_and_validate() -> None:
    """The message names the backend and its provider; validate finds it before a run."""
    from polarinterp.config import resolve
    from polarinterp.config.load import parse_config
    from polarinterp.run.preflight import preflight_config

    rec = BackendRecord(name="ghost", kind="geodesic", factory=lazy("polarinterp_nowhere.g:Geo"),
                        capabilities=frozenset({"distances", "paths"}))  # fmt: skip
    pm = get_plugin_manager(autoload=False, plugins=[("ghosts", _Plugin(rec))])
    with pytest.raises(PluginError) as err:
        pm.create_backend("geodesic", "ghost", None)
    assert str(err.value) == ("geodesic backend 'ghost' (plugin 'ghosts'): cannot load its "
                              "factory 'polarinterp_nowhere.g:Geo': No module named "
                              "'polarinterp_nowhere'")  # fmt: skip
    design = {"design": {"method": "smoothest"}}
    cfg = parse_config({"mesh": "icosphere:1", "N": 4, "frames": 2, "keyframes": [design] * 2,
                        "backends": {"geodesic": "ghost"}}, source="c.yaml")  # fmt: skip
    issues = preflight_config(resolve(cfg, pm), pm)
    assert [(i.path, i.message) for i in issues] == [("backends.geodesic", str(err.value))]
    cfg = parse_config({"mesh": "icosphere:1", "N": 4, "frames": 2, "keyframes": [design] * 2},
                       source="c.yaml")  # fmt: skip
    assert preflight_config(resolve(cfg, pm), pm) == []  # the built-ins' factories load


def test_create_validates_options_and_builds_stage_with_backends() -> None:
    pm = get_plugin_manager(builtins=False, autoload=False, plugins=[DoublesPlugin()])
    backend = pm.create_backend("poisson", "double-direct", {"tolerance": 1e-3})
    assert backend.options.tolerance == 1e-3
    with pytest.raises(Exception, match="tolerance"):
        pm.create_backend("poisson", "double-direct", {"tolerance": -1})
    lp = pm.create_backend("lp", "double-lp")
    geo = pm.create_backend("geodesic", "double-geodesic")
    matcher = pm.create_stage("matcher", "double", {"integer": True}, {"lp": lp, "geodesic": geo})
    assert matcher.options.integer is True
    assert matcher.backend("lp") is lp and matcher.backend("geodesic") is geo
    with pytest.raises(PluginError, match=r"matcher .double. needs a geodesic backend"):
        pm.create_stage("matcher", "double", None, {"lp": lp})
    rec = pm.stage("matcher", "double")
    assert rec.required_backend_capabilities(rec.options_model(integer=True)) == {"milp"}
    assert rec.required_backend_capabilities() == frozenset()
    assert rec.backend_kinds == ("lp", "geodesic")


def test_observer_hooks_time_stage_calls() -> None:
    seen: list[tuple] = []

    class Observer:
        @hookimpl
        def polarinterp_before_stage(self, stage: str, name: str, context: StageContext) -> None:
            seen.append(("before", stage, name, context.run_id))

        @hookimpl
        def polarinterp_after_stage(self, stage: str, name: str, context: StageContext,
                                    result: object, seconds: float) -> None:
            seen.append(("after", stage, name, result, seconds))

    pm = get_plugin_manager(builtins=False, autoload=False, plugins=[Observer()])
    ctx = StageContext(run_id="r1")
    result, seconds = pm.call_stage("matcher", "lp", ctx, lambda x: x * 2, 21)
    assert result == 42 and seconds >= 0
    assert seen[0] == ("before", "matcher", "lp", "r1")
    assert seen[1][:4] == ("after", "matcher", "lp", 42) and seen[1][4] == seconds
    with pytest.raises(ZeroDivisionError), pm.observe_stage("splatter", "x", ctx) as obs:
        obs.result = 1 / 0
    assert seen[-1][0] == "before"  # no after-hook for a failed stage


def test_describe_rows() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pm = get_plugin_manager(autoload=False, plugins=[DoublesPlugin()])
    rows = {(r["type"], r["kind"], r["name"]): r for r in pm.describe()}
    missing = rows[("backend", "lp", "double-missing")]
    assert missing["available"] is False and missing["missing"] == [MISSING_MODULE]
    assert rows[("backend", "lp", "highs-milp")]["capabilities"] == ["lp", "milp"]
    assert rows[("stage", "matcher", "double")]["backend_kind"] == "lp"
    assert ("mesh", "mesh", "icosphere") in rows


def test_stage_options_errors_are_typed() -> None:
    from polarinterp.errors import ConfigError
    from polarinterp.testing.doubles import DoubleSync

    with pytest.raises(ConfigError, match="iterations"):
        DoubleSync({"iterations": 0})
    assert DoubleSync({"iterations": 3}).options.iterations == 3


def test_a_disabled_or_not_autoloaded_plugin_is_named_as_such(tmp_path, monkeypatch) -> None:
    from polarinterp.config import ConfigValidationError, parse_config, resolve

    src = ("from polarinterp import hookimpl\n"
           "from polarinterp.records import BackendRecord\n"
           "@hookimpl\ndef polarinterp_register_backends():\n"
           "    return [BackendRecord(name='off-lp', kind='lp', factory=dict)]\n")  # fmt: skip
    write_fake_distribution(tmp_path, "off-dist", "1.0", {"offep": "off_mod"}, {"off_mod.py": src})
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    cfg = parse_config({
        "mesh": "icosphere", "N": 4, "frames": 2, "plugins": ["off-dist"],
        "keyframes": [{"design": {"method": "smoothest"}}, {"design": {"method": "smoothest"}}],
        "backends": {"lp": "off-lp"},
    }, source="c.yaml")  # fmt: skip
    for value in ("off-dist", "offep"):  # by distribution or entry-point name
        monkeypatch.setenv(DISABLE_ENV, value)
        pm = get_plugin_manager()
        assert pm.disabled_as("off-dist") is not None and pm.disabled_as("offep") is not None
        with pytest.raises(ConfigValidationError) as err:
            resolve(cfg, pm)
        text = str(err.value)
        assert ("c.yaml: plugins[0]: off-dist 1.0 (entry point 'offep') is disabled by "
                f"{DISABLE_ENV} — remove 'off-dist' from {DISABLE_ENV}") in text
        assert "unknown lp backend 'off-lp'" in text and f"disabled by {DISABLE_ENV}: off-dist" \
            in text
    monkeypatch.delenv(DISABLE_ENV)
    monkeypatch.setenv(AUTOLOAD_ENV, "1")
    off = rf"plugin 'off-dist' is not loaded: third-party plugins are off \({AUTOLOAD_ENV}"
    with pytest.raises(ConfigValidationError, match=off):
        resolve(cfg, get_plugin_manager())
    monkeypatch.delenv(AUTOLOAD_ENV)
    assert resolve(cfg, get_plugin_manager()).backends["lp"].name == "off-lp"


def test_registration_mistakes_say_how_to_fix_them() -> None:

    from polarinterp.stages import Synchronizer

    class Sync(Synchronizer):
        name = "mine"

        def synchronize(self, problem):  # pragma: no cover - never called
            raise AssertionError

    class YieldsClass:
        @hookimpl
        def polarinterp_register_stages(self):
            yield Sync

    class ReturnsOne:
        @hookimpl
        def polarinterp_register_stages(self):
            return Sync.record()  # one record, not an iterable: accepted

    with pytest.warns(PluginLoadWarning):
        pm = get_plugin_manager(autoload=False, plugins=[("yc", YieldsClass())])
        pm.stages()
    assert pm.failed["yc"].error == ("polarinterp_register_stages yielded the class Sync, not a "
                                     "StageRecord: yield Sync.record()")
    pm = get_plugin_manager(autoload=False, plugins=[("one", ReturnsOne())])
    assert pm.stage("synchronizer", "mine").provider.plugin == "one"

    class NoDefault(BaseModel):
        model_config = ConfigDict(extra="forbid")
        iterations: int
        damping: float

    with pytest.raises(PluginError, match=r"must give every field a default \(without one: "
                                          r"iterations, damping\)"):
        BackendRecord(name="x", kind="lp", factory=dict, options_model=NoDefault)

    class BadDefaults(BaseModel):  # pydantic itself never checks a default
        model_config = ConfigDict(extra="forbid")
        scale: float = Field(default=-1.0, gt=0)
        spread: Literal["linear", "none"] = "diagonal"  # type: ignore[assignment]
        ok: int = 3

    with pytest.raises(PluginError) as err:
        BackendRecord(name="x", kind="lp", factory=dict, options_model=BadDefaults)
    assert str(err.value) == (
        "lp backend 'x': options model BadDefaults has a default its own constraints refuse: "
        "scale: input should be greater than 0 (got -1.0); spread: input should be 'linear' or "
        "'none' (got 'diagonal')")


def test_describe_lists_a_plugins_records_under_their_kind() -> None:
    pm = get_plugin_manager(autoload=False, plugins=[("mine", _Plugin(_rec("my-lp", "lp")))])
    kinds = [r["kind"] for r in pm.describe() if r["type"] == "backend"]
    names = [r["name"] for r in pm.describe() if r["type"] == "backend"]
    assert kinds == sorted(kinds, key=BACKEND_KINDS.index)  # grouped, in the kinds' order
    lp = [n for n, k in zip(names, kinds, strict=True) if k == "lp"]
    assert lp[-1] == "my-lp" and len(lp) > 1  # after the built-in lp backends


def test_a_conflicted_default_is_refused_not_silently_replaced() -> None:
    """A plugin's matcher named 'lp' (the default matcher): a config that names no matcher
    is refused with the conflict, instead of quietly running the next default; one that
    names another matcher runs; the plugins listing still works."""
    from polarinterp.plugins.matcher import FlowMatcher

    from polarinterp.config import ConfigValidationError, parse_config, resolve

    class Mine(FlowMatcher):
        name = "lp"

    class P:
        @hookimpl
        def polarinterp_register_stages(self):
            yield Mine.record()

    pm = get_plugin_manager(autoload=False)
    assert pm.default_stage("matcher").name == "lp"
    with pytest.warns(PluginLoadWarning):
        pm = get_plugin_manager(autoload=False, plugins=[("mine", P())])
        pm.stages()
    with pytest.raises(PluginError, match=r"matcher 'lp' is provided twice: .* \(it would be the "
                                          r"default matcher: name another"):  # fmt: skip
        pm.default_stage("matcher")
    base = {"mesh": "icosphere", "N": 4, "frames": 2,
            "keyframes": [{"design": {"method": "smoothest"}},
                          {"design": {"method": "smoothest"}}]}  # fmt: skip
    with pytest.raises(ConfigValidationError) as err:
        resolve(parse_config(base, source="c.yaml"), pm)
    assert "c.yaml: stages.matcher: matcher 'lp' is provided twice" in str(err.value)
    with pytest.raises(ConfigValidationError) as err:
        resolve(parse_config(dict(base, stages={"matcher": "lp"}), source="c.yaml"), pm)
    assert "c.yaml: stages.matcher.name: matcher 'lp' is provided twice" in str(err.value)
    ok = resolve(parse_config(dict(base, stages={"matcher": "milp"}), source="c.yaml"), pm)
    assert ok.stages["matcher"].name == "milp"
    rows = [r for r in pm.describe() if r["type"] == "stage" and r["kind"] == "matcher"]
    assert rows and not any(r["default"] for r in rows)  # no default shown: it is conflicted


def test_a_hook_argument_the_spec_lacks_is_said_plainly() -> None:
    class R10:
        @hookimpl
        def polarinterp_before_stage(self, stage, name, context, config):
            return None

    with pytest.warns(PluginLoadWarning):
        pm = get_plugin_manager(autoload=False, plugins=[("r10", R10())])
    assert pm.failed["r10"].error == (
        "hook polarinterp_before_stage takes argument(s) {'config'} its specification does not "
        "give (it gives: stage, name, context; see polarinterp.hookspecs)")


def test_a_required_capability_no_backend_has_is_called_a_typo() -> None:
    """Not "run-wide sdp backend 'scs' lacks 'complexx'", which blamed the built-in."""
    from polarinterp.config import ConfigValidationError, parse_config, resolve
    from polarinterp.testing.doubles import DoubleSync

    rec = StageRecord(name="typo-sync", stage="synchronizer", factory=DoubleSync,
                      backend_kind="sdp", required_capabilities={"complex_hermitan"})  # fmt: skip

    class Typo:
        @hookimpl
        def polarinterp_register_stages(self):
            return rec

    pm = get_plugin_manager(autoload=False, plugins=[("typo", Typo())])
    design = {"design": {"method": "smoothest"}}
    for backends in ({}, {"sdp": "scs"}):
        cfg = parse_config({"mesh": "icosphere", "N": 4, "frames": 2, "keyframes": [design] * 2,
                            "stages": {"synchronizer": "typo-sync"}, "backends": backends},
                           source="c.yaml")  # fmt: skip
        with pytest.raises(ConfigValidationError) as err:
            resolve(cfg, pm)
        assert str(err.value).startswith("c.yaml: stages.synchronizer")  # (.backend if named)
        assert (": synchronizer 'typo-sync' requires sdp capability "
                "'complex_hermitan', which no registered sdp backend has (did you mean "
                "'complex_hermitian'?): a typo in its required capabilities?") in str(err.value)
