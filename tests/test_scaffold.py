"""``polarinterp new-plugin``: every generated package passes the kit; a third-party
heuristic written into a generated package passes it, its own tests and a YAML run; the
pytest plugin checks installed entry points and reports broken ones."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib
import yaml

from polarinterp.cli import main
from polarinterp.records import BACKEND_KINDS, STAGE_KINDS
from polarinterp.registry import AUTOLOAD_ENV, ENTRY_POINT_GROUP, get_plugin_manager
from polarinterp.scaffold import PluginSpec, plan_plugin, write_plugin
from polarinterp.testing import check_plugin
from polarinterp.testing.doubles import write_fake_distribution

pytest.importorskip("polarinterp.plugins")

SPECS = (
    [PluginSpec(f"sc-{k.replace('_', '-')}", stage=k) for k in STAGE_KINDS]
    + [PluginSpec(f"sc-{k}-backend", backend=k) for k in BACKEND_KINDS]
    + [PluginSpec(f"sc-h-{k.replace('_', '-')}", stage=k, heuristic=True) for k in STAGE_KINDS]
    + [PluginSpec("sc-both", stage="splatter", backend="geodesic")]
)


def _import_generated(root: Path, spec: PluginSpec, monkeypatch) -> object:
    monkeypatch.syspath_prepend(str(root / "src"))
    importlib.invalidate_caches()
    return importlib.import_module(f"{spec.package}.plugin")


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.dist)
def test_every_generated_package_passes_the_kit(spec, tmp_path, monkeypatch) -> None:
    root = write_plugin(spec, tmp_path / spec.dist)
    plugin = _import_generated(root, spec, monkeypatch)
    counts = check_plugin(plugin)
    assert counts == {"backends": int(spec.backend is not None),
                      "stages": int(spec.stage is not None), "meshes": 0,
                      "numerical": int(spec.backend is not None) + int(spec.stage is not None)}
    pm = get_plugin_manager(builtins=False, autoload=False, plugins=[("x", plugin)])
    if spec.stage:
        assert pm.stage(spec.stage, spec.impl).heuristic is spec.heuristic
    project = tomllib.loads((root / "pyproject.toml").read_text())
    assert project["project"]["entry-points"][ENTRY_POINT_GROUP] == {
        spec.entry: f"{spec.package}.plugin"}
    assert f"--polarinterp-dist={spec.dist}" in project["tool"]["pytest"]["ini_options"]["addopts"]


def test_generated_code_is_ruff_clean(tmp_path) -> None:
    ruff = Path(sys.executable).with_name("ruff")
    if not ruff.exists():
        pytest.skip("ruff is not installed next to this interpreter")
    for spec in SPECS:
        write_plugin(spec, tmp_path / spec.dist)
    proc = subprocess.run([str(ruff), "check", str(tmp_path), "--no-cache"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout


def test_cli_writes_the_package_and_refuses_bad_input(tmp_path, capsys) -> None:
    target = tmp_path / "pkg"
    assert main(["new-plugin", "polarinterp-greedy", "--stage", "matcher", "--heuristic",
                 "--dir", str(target)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert str(target / "src/polarinterp_greedy/stage.py") in out
    assert out[-1].startswith("next: pip install -e")
    assert 'frozenset({"heuristic"})' in (target / "src/polarinterp_greedy/stage.py").read_text()
    for argv, message in [
        (["new-plugin", "polarinterp-greedy", "--stage", "matcher", "--dir", str(target)],
         "directory exists and is not empty"),
        (["new-plugin", "bad name!", "--stage", "matcher", "--dir", str(tmp_path / "x")],
         "is not a distribution name"),
        (["new-plugin", "polarinterp-x", "--dir", str(tmp_path / "y")],
         "give --stage KIND, --backend KIND or both"),
        (["new-plugin", "polarinterp-x", "--backend", "lp", "--heuristic",
          "--dir", str(tmp_path / "z")], "--heuristic describes a stage"),
        (["new-plugin", "polarinterp-cg", "--backend", "poisson", "--dir", str(tmp_path / "w")],
         "poisson backend 'cg' is built in; choose another implementation name with "
         "--impl-name"),
        (["new-plugin", "chain", "--stage", "synchronizer", "--dir", str(tmp_path / "w")],
         "synchronizer 'chain' is built in"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and err[0].startswith("polarinterp: error: ") and message in err[0]
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
    assert not (tmp_path / "w").exists()
    assert main(["new-plugin", "polarinterp-cg", "--backend", "poisson", "--impl-name", "my-cg",
                 "--dir", str(tmp_path / "w")]) == 0  # fmt: skip
    backend = (tmp_path / "w/src/polarinterp_cg/backend.py").read_text()
    assert 'name: ClassVar[str] = "my-cg"' in backend
    capsys.readouterr()
    assert main(["new-plugin", "polarinterp-greedy", "--backend", "sdp", "--dir", str(target),
                 "--force"]) == 0
    assert not (target / "src/polarinterp_greedy/stage.py").exists()  # replaced, not merged


#: What a third-party author writes into the generated matcher, from the reference alone:
#: a greedy heuristic (each source to its cheapest target, the last row balances).
GREEDY = '''

def _greedy_plan(C, q0, q1):
    T = np.zeros(C.shape, dtype=np.int64)
    for i in range(C.shape[0] - 1):
        T[i, int(np.argmin(C[i]))] = q0[i]
    if C.shape[0]:
        T[-1] = q1 - T[:-1].sum(axis=0)
    return T
'''


def _write_greedy_package(root: Path) -> PluginSpec:
    spec = PluginSpec("polarinterp-greedy", stage="matcher", heuristic=True)
    write_plugin(spec, root)
    stage = root / "src" / "polarinterp_greedy" / "stage.py"
    text = stage.read_text()
    start = text.index("        problem.validate()\n")
    end = text.index("        return Matching(")
    body = (
        "        problem.validate()\n"
        "        cost = np.asarray(problem.cost, dtype=np.float64)\n"
        "        plan = _greedy_plan(cost, np.asarray(problem.sources.index),\n"
        "                            np.asarray(problem.targets.index))\n"
        "        frac = 0.0\n"
        "        res = type('R', (), {'solver': 'greedy'})\n"
    )
    text = text[:start] + body + text[end:] + GREEDY
    stage.write_text(text)
    return spec


def _env(*paths: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(p) for p in paths))
    env.pop(AUTOLOAD_ENV, None)
    env.pop("POLARINTERP_DISABLE_PLUGINS", None)
    return env


def test_a_third_party_heuristic_passes_its_tests_and_runs_from_yaml(tmp_path,
                                                                     monkeypatch) -> None:
    root = tmp_path / "polarinterp-greedy"
    spec = _write_greedy_package(root)
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    write_fake_distribution(tmp_path / "site", project["name"], project["version"],
                            project["entry-points"][ENTRY_POINT_GROUP])
    # its generated tests (the kit) and the pytest plugin on its installed entry point
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
                          capture_output=True, text=True, cwd=root, timeout=300,
                          env=_env(root / "src", tmp_path / "site"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 passed" in proc.stdout
    # selected from YAML, end to end
    monkeypatch.syspath_prepend(str(root / "src"))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.delenv(AUTOLOAD_ENV, raising=False)
    config = tmp_path / "run.yaml"
    config.write_text(yaml.safe_dump({
        "mesh": "disk:6", "N": 1, "frames": 4,
        "keyframes": [{"design": {"method": "prescribed",
                                  "singularities": [{"vertex": 30, "index": 1}]}},
                      {"design": {"method": "prescribed",
                                  "singularities": [{"vertex": 60, "index": 1}]}}],
        "plugins": ["polarinterp-greedy"],
        "stages": {"matcher": "greedy"},
    }))
    from polarinterp.run import run_config

    res = run_config(config)
    st = res.segments[0].statuses["matcher"]
    assert (st["solver"], st["status"]) == ("greedy", "feasible")
    assert res.choices.stages["matcher"].provider.distribution == spec.dist


def test_the_pytest_plugin_reports_broken_and_missing_distributions(tmp_path) -> None:
    site = tmp_path / "site"
    write_fake_distribution(site, "typo-dist", "0.2", {"typo": "typo_scaffold_mod"}, {
        "typo_scaffold_mod.py": "from polarinterp import hookimpl\n\n@hookimpl\n"
                                "def polarinterp_register_stage():\n    return []\n"})
    write_fake_distribution(site, "empty-dist", "0.1", {}, {})
    backend = ("from polarinterp import hookimpl\n"
               "from polarinterp.records import BackendRecord\n"
               "@hookimpl\ndef polarinterp_register_backends():\n"
               "    return [BackendRecord(name={name!r}, kind='poisson', factory=dict)]\n")
    for dist, ep, name in [("cg-dist", "cgep", "cg"), ("twin-a", "twa", "twin"),
                           ("twin-b", "twb", "twin")]:
        write_fake_distribution(site, dist, "1.0", {ep: f"{ep}_scaffold_mod"},
                                {f"{ep}_scaffold_mod.py": backend.format(name=name)})
    (tmp_path / "tests").mkdir()
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         "-p", "polarinterp.testing.pytest_plugin", "--polarinterp-dist=typo-dist",
         "--polarinterp-dist=no-such-dist", "--polarinterp-dist=empty-dist",
         "--polarinterp-dist=cg-dist", "--polarinterp-dist=twin-a", "tests"],
        capture_output=True, text=True, cwd=tmp_path, timeout=300, env=_env(site),
    )
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    assert "5 failed" in out
    assert ("polarinterp[cg-dist:cgep]: poisson backend 'cg' is also built in, so a config could "
            "not choose it") in out
    assert ("polarinterp[twin-a:twa]: poisson backend 'twin' is provided twice: by twin-") in out
    assert ("polarinterp[typo-dist:typo]: typo-dist 0.2 (entry point 'typo') was refused: "
            "unknown hook 'polarinterp_register_stage' (did you mean "
            "'polarinterp_register_stages'?)") in out
    assert "distribution 'no-such-dist' is not installed" in out
    assert "distribution 'empty-dist' declares no entry point in the 'polarinterp' group" in out


def test_plan_is_deterministic_and_names_follow_the_dist() -> None:
    spec = PluginSpec("polarinterp-my.thing", stage="synchronizer", backend="sdp")
    assert (spec.package, spec.entry, spec.impl) == ("polarinterp_my_thing", "my.thing",
                                                     "my.thing")
    files = plan_plugin(spec)
    assert files == plan_plugin(spec)
    assert "class MyThingSynchronizer(Synchronizer):" in files["src/polarinterp_my_thing/stage.py"]
    assert "class MyThingSDP(SemidefiniteProgram):" in files["src/polarinterp_my_thing/backend.py"]
    assert "`synchronizer 'my.thing'`, `sdp backend 'my.thing'`" in files["README.md"]


@pytest.mark.parametrize("backend", [None, "lp"])
def test_generated_readme_has_balanced_code_fences(backend) -> None:
    """Every ``` opens and closes: nothing after a block renders as code by mistake."""
    files = plan_plugin(PluginSpec("polarinterp-fences", stage="matcher", backend=backend))
    fences = [ln for ln in files["README.md"].splitlines() if ln.startswith("```")]
    assert len(fences) % 2 == 0 and all(f != "```" for f in fences[::2]), fences
