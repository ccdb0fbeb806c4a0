"""Built-in stage plugins: conformance, YAML selection, alternative pairs, third parties."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np
import polarinterp.plugins as builtin_plugins
import pytest
from pydantic import BaseModel, ConfigDict

from polarinterp import hookimpl
from polarinterp.config import resolve
from polarinterp.config.load import parse_config
from polarinterp.errors import InputError, TopologyError
from polarinterp.field import NRoSyField
from polarinterp.numerics.sites import keyframe_sites
from polarinterp.records import STAGE_KINDS
from polarinterp.registry import get_plugin_manager
from polarinterp.run import assemble, interpolate, run_config, run_stages
from polarinterp.run.keyframes import keyframe_field
from polarinterp.stages import (
    MagnitudeInterpolator,
    MagnitudeProblem,
    MagnitudeSequence,
    SynchronizationProblem,
)
from polarinterp.testing import check_plugin, check_stage
from tests.pipeline_helpers import keyframe_indices

ANNULUS = {  # a +1 singularity merges into the outer loop: eq. 6 is active
    "mesh": "annulus:8",
    "N": 1,
    "frames": 8,
    "keyframes": [
        {
            "design": {
                "method": "prescribed",
                "singularities": [{"vertex": 300, "index": 1}],
                "boundary_indices": [-1, 0],
            }
        },
        {"design": {"method": "prescribed", "singularities": [], "boundary_indices": [0, 0]}},
    ],
}
TORUS = {  # genus 1: the generator stage is active
    "mesh": {"name": "torus", "options": {"nu": 32}},
    "N": 1,
    "frames": 8,
    "keyframes": [
        {
            "design": {
                "method": "prescribed",
                "singularities": [{"vertex": 10, "index": 1}, {"vertex": 200, "index": -1}],
            }
        },
        {
            "design": {
                "method": "prescribed",
                "singularities": [{"vertex": 50, "index": 1}, {"vertex": 300, "index": -1}],
            }
        },
    ],
}


@pytest.fixture(scope="module")
def pm():
    return get_plugin_manager(autoload=False)


def run(data: dict, pm: Any, **stages: Any) -> Any:
    cfg = parse_config(dict(data, stages=dict(data.get("stages", {}), **stages)), source="test")
    return run_config(cfg, pm=pm, baseline=False)


def test_every_stage_kind_has_a_default_builtin(pm) -> None:
    for kind in STAGE_KINDS:
        rec = pm.default_stage(kind)
        assert rec is not None and rec.provider.builtin, kind
    defaults = {k: pm.default_stage(k).name for k in STAGE_KINDS}
    assert defaults == {
        "preprocessor": "polar",
        "matcher": "lp",
        "splatter": "geodesic",
        "boundary_optimizer": "exact",
        "generator_solver": "dp",
        "detail_interpolator": "closed",
        "reconstructor": "tree",
        "synchronizer": "chain",
        "magnitude_interpolator": "log",
    }


def test_builtin_stages_pass_the_conformance_kit() -> None:
    counts = check_plugin(builtin_plugins)
    assert counts["stages"] == len(builtin_plugins.BUILTIN_STAGES)


def test_matchers_and_synchronizers_directly(pm) -> None:
    lp = pm.default_backend("lp", {"milp"}).create()
    for name in ("lp", "milp"):
        check_stage(pm.create_stage("matcher", name, backends={"lp": lp}))
    check_stage(pm.create_stage("matcher", "flow"))
    sdp = pm.default_backend("sdp").create()
    check_stage(pm.create_stage("synchronizer", "sdp", backends={"sdp": sdp}))
    chain = pm.create_stage("synchronizer", "chain")
    check_stage(chain)
    bad = SynchronizationProblem(np.zeros((3, 3), complex), np.array([0]), np.array([1 + 0j]))
    with pytest.raises(InputError, match="first and last"):
        chain.synchronize(bad)


def test_stage_driven_run_equals_the_pipeline_function(pm) -> None:
    data = dict(TORUS, backends={"geodesic": "dijkstra"})
    res = run(data, pm)
    mesh = res.mesh
    ref = interpolate(
        mesh, res.keyframes[0], res.keyframes[1], 8, backends={"geodesic": "dijkstra"}, pm=pm
    )
    assert np.array_equal(res.vertex_indices, ref.vertex_indices)
    assert np.array_equal(res.generator_indices, ref.generator_indices)
    d = np.angle(np.exp(1j * (res.angles - ref.angles)))
    assert np.abs(d).max() < 1e-8
    assert res.metrics["singularities_match"] and res.metrics["index_theorem"]


@pytest.mark.parametrize("name", ["milp", "cvxpy", "flow"])
def test_matchers_agree_with_lp(pm, name: str) -> None:
    ref = run(TORUS, pm)
    alt = run(TORUS, pm, matcher=name)
    assert alt.resolved.stages["matcher"].name == name
    a, b = ref.segments[0].statuses["matcher"], alt.segments[0].statuses["matcher"]
    assert b["integral"] and a["objective"] == pytest.approx(b["objective"], rel=1e-9)


def test_boundary_exact_and_cg_agree(pm) -> None:
    ex = run(ANNULUS, pm)
    cg = run(ANNULUS, pm, boundary_optimizer="cg")
    assert cg.resolved.stages["boundary_optimizer"].name == "cg"
    assert np.abs(ex.segments[0].psi_v - cg.segments[0].psi_v).max() < 1e-6
    assert cg.metrics["singularities_match"]


def test_detail_closed_and_cg_agree(pm) -> None:
    a = run(TORUS, pm)
    b = run(TORUS, pm, detail_interpolator="cg")
    assert np.abs(a.segments[0].psi_f - b.segments[0].psi_f).max() < 1e-8


def test_reconstruct_tree_and_lsq_agree(pm) -> None:
    a = run(TORUS, pm)
    b = run(TORUS, pm, reconstructor="lsq")
    d = np.angle(np.exp(1j * a.N * (a.angles - b.angles))) / a.N
    assert np.abs(d).max() < 1e-8


def test_generators_dp_never_worse_than_greedy(pm) -> None:
    a = run(TORUS, pm)
    b = run(TORUS, pm, generator_solver="greedy")
    c = run(TORUS, pm, generator_solver="fixed")
    oa, ob = (r.segments[0].statuses["generator_solver"]["objective"] for r in (a, b))
    assert oa <= ob + 1e-9
    assert np.array_equal(c.generator_indices[[0, -1]], a.generator_indices[[0, -1]])


def test_sync_chain_never_worse_than_eigen_and_sdp(pm) -> None:
    chain = run(ANNULUS, pm)
    for name in ("eigen", "sdp"):
        alt = run(ANNULUS, pm, synchronizer=name)
        assert alt.segments[0].statuses["synchronizer"]["solver"] != "chain-exact"
        o_chain = chain.segments[0].statuses["synchronizer"]["objective"]
        assert o_chain >= alt.segments[0].statuses["synchronizer"]["objective"] - 1e-6
        assert alt.metrics["singularities_match"] and alt.metrics["keyframe_error"] < 1e-6


def test_splatter_options_and_linear_magnitudes(pm) -> None:
    res = run(
        ANNULUS,
        pm,
        splatter={"name": "geodesic", "options": {"loop_times": None}},
        magnitude_interpolator="linear",
    )
    assert res.resolved.stages["splatter"].options["loop_times"] is None
    assert res.metrics["singularities_match"]
    with pytest.raises(Exception, match="loop_times"):
        run(ANNULUS, pm, splatter={"name": "geodesic", "options": {"loop_times": [0.8, 0.2]}})


def test_linear_pipeline(pm) -> None:
    res = run(dict(ANNULUS, pipeline="linear"), pm)
    assert res.stage_times == {} and res.segments[0].transfers() == []
    assert res.angles.shape == (9, res.mesh.n_faces)
    assert res.keyframes[0].angle_error(res.field(0)).max() < 1e-12


def test_three_keyframes_are_continuous(pm) -> None:
    data = dict(
        ANNULUS,
        frames=8,
        keyframes=[
            dict(ANNULUS["keyframes"][0], t=0.0),
            {"t": 0.5, "design": {"method": "smoothest"}},
            dict(ANNULUS["keyframes"][1], t=1.0),
        ],
    )
    res = run(data, pm)
    assert res.keyframe_frames == [0, 4, 8] and len(res.segments) == 2
    for kf, key in zip(res.keyframe_frames, res.keyframes, strict=True):
        assert res.field(kf).angle_error(key).max() < 1e-6
    assert res.stage_times["preprocessor"]["calls"] == 3
    assert res.stage_times["matcher"]["calls"] == 2


def test_identical_keyframes_give_a_constant_sequence(pm) -> None:
    k = ANNULUS["keyframes"][0]
    res = run(dict(ANNULUS, keyframes=[k, k]), pm)
    d = np.angle(np.exp(1j * (res.angles - res.angles[0])))
    assert np.abs(d).max() < 1e-8


def test_single_step(pm) -> None:
    res = run(dict(TORUS, frames=1), pm)
    assert res.n_frames == 2 and res.metrics["keyframe_error"] < 1e-6


def test_run_stages_rejects_bad_keyframes(pm) -> None:
    res = run(TORUS, pm)
    assembly = assemble(res.resolved.choices, pm)
    bad = NRoSyField.unit(2, res.keyframes[1].angles)
    with pytest.raises(InputError, match="symmetry orders"):
        run_stages(res.mesh, [res.keyframes[0], bad], [0, 8], assembly, pm)
    with pytest.raises(InputError, match="strictly increasing"):
        run_stages(res.mesh, res.keyframes, [0, 0], assembly, pm)
    other = NRoSyField.unit(1, np.zeros(res.mesh.n_faces + 2))
    with pytest.raises(InputError, match="another mesh"):
        run_stages(res.mesh, [res.keyframes[0], other], [0, 8], assembly, pm)


def test_unbalanced_indices_are_a_topology_error(pm) -> None:
    res = run(TORUS, pm)
    pre = pm.create_stage("preprocessor", "polar")
    p0 = pre.decompose(res.mesh, keyframe_field(res.mesh, res.keyframes[0]))
    vi = p0.vertex_indices.copy()
    vi[np.flatnonzero(vi)[0]] += 1  # corrupted: breaks the index theorem
    bad = dataclasses.replace(p0, vertex_indices=vi)
    with pytest.raises(TopologyError, match="index theorem"):
        keyframe_sites(
            res.mesh, keyframe_indices(res.mesh, p0), keyframe_indices(res.mesh, bad)
        )


# -- a third-party stage selected from YAML is called, and the observers see it -----------
class _Opts(BaseModel):
    model_config = ConfigDict(extra="forbid")
    power: float = 1.0


class CountingMagnitudes(MagnitudeInterpolator):
    """Test stage: linear magnitudes, counting its calls."""

    name: ClassVar[str] = "counting"
    Options: ClassVar[type[BaseModel]] = _Opts
    calls: ClassVar[list[int]] = []

    def interpolate(self, mesh: Any, problem: MagnitudeProblem) -> MagnitudeSequence:
        """Linear in time, to the power ``power``."""
        CountingMagnitudes.calls.append(len(problem.times))
        t = np.asarray(problem.times)[:, None] ** self.options.power  # type: ignore[attr-defined]
        return MagnitudeSequence((1 - t) * problem.start[None, :] + t * problem.end[None, :])


class ThirdParty:
    """A plugin with one stage and two observer hooks."""

    def __init__(self) -> None:
        self.before: list[tuple[str, str]] = []
        self.after: list[tuple[str, str, float]] = []

    @hookimpl
    def polarinterp_register_stages(self):
        yield CountingMagnitudes.record()

    @hookimpl
    def polarinterp_before_stage(self, stage, name, context) -> None:
        self.before.append((stage, name))

    @hookimpl
    def polarinterp_after_stage(self, stage, name, context, result, seconds) -> None:
        assert context.run_id and context.config["N"] == 1
        self.after.append((stage, name, seconds))


def test_third_party_stage_from_yaml_is_called_and_observed() -> None:
    plugin = ThirdParty()
    pm = get_plugin_manager(autoload=False, plugins=[plugin])
    CountingMagnitudes.calls.clear()
    res = run(ANNULUS, pm, magnitude_interpolator={"name": "counting", "options": {"power": 2.0}})
    assert CountingMagnitudes.calls == [9]
    assert ("magnitude_interpolator", "counting") in plugin.before
    seen = {(s, n) for s, n, _ in plugin.after}
    assert ("magnitude_interpolator", "counting") in seen
    assert {s for s, _ in seen} == set(STAGE_KINDS)  # every stage went through call_stage
    assert res.stage_times["magnitude_interpolator"]["name"] == "counting"
    assert res.resolved.stages["magnitude_interpolator"].options == {"power": 2.0}
    prov = res.resolved.stages["magnitude_interpolator"].provider
    assert not prov.builtin


class RaisingObserver:
    """An observer with a bug: it breaks every run, whatever stages the run uses."""

    def __init__(self, hook: str) -> None:
        self.hook = hook

    @hookimpl
    def polarinterp_before_stage(self, stage, name, context) -> None:
        if self.hook == "before" and stage == "splatter":
            raise ValueError("observer exploded")

    @hookimpl
    def polarinterp_after_stage(self, stage, name, context, result, seconds) -> None:
        if self.hook == "after":
            {}["missing"]


@pytest.mark.parametrize("hook, what", [("before", "ValueError: observer exploded"),
                                        ("after", "KeyError: 'missing'")])  # fmt: skip
def test_a_raising_observer_is_named(hook, what) -> None:
    from polarinterp.errors import PluginError
    from polarinterp.records import Provider
    from polarinterp.registry import DISABLE_ENV

    pm = get_plugin_manager(builtins=True, autoload=False)
    pm.register_plugin(RaisingObserver(hook), name="spy",
                       provider=Provider(plugin="spy", distribution="polarinterp-spy",
                                         version="0.3", entry_point=True))  # fmt: skip
    with pytest.raises(PluginError) as info:
        run(ANNULUS, pm)
    msg = str(info.value)
    assert msg.startswith(f"polarinterp_{hook}_stage of polarinterp-spy 0.3 (entry point 'spy') "
                          f"raised {what} (at tests/test_run_stages.py:")  # fmt: skip
    assert f"{DISABLE_ENV}=polarinterp-spy" in msg and "\n" not in msg
    assert isinstance(info.value.__cause__, ValueError | KeyError)


def test_resolution_reports_missing_milp_capability(pm) -> None:
    from polarinterp.config import ConfigValidationError

    cfg = parse_config(
        dict(TORUS, stages={"matcher": "milp"}, backends={"lp": "highs-lp"}), source="t"
    )
    with pytest.raises(ConfigValidationError, match="milp"):
        resolve(cfg, pm)


def test_plugin_template_matcher_runs_from_yaml(monkeypatch) -> None:
    """The examples/plugin-template matcher (and its scipy backend) selected by name."""
    import importlib
    import sys
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "examples" / "plugin-template" / "src"
    monkeypatch.syspath_prepend(str(src))
    for name in [m for m in sys.modules if m.startswith("polarinterp_template")]:
        monkeypatch.delitem(sys.modules, name)
    plugin = importlib.import_module("polarinterp_template.plugin")
    watcher = ThirdParty()
    pm = get_plugin_manager(autoload=False, plugins=[("template", plugin), watcher])
    res = run(TORUS, pm, matcher={"name": "template", "backend": "template"})
    assert ("matcher", "template") in {(s, n) for s, n, _ in watcher.after}
    ref = run(TORUS, get_plugin_manager(autoload=False))
    a, b = (r.segments[0].statuses["matcher"]["objective"] for r in (res, ref))
    assert a == pytest.approx(b, rel=1e-9)
    assert res.metrics["singularities_match"]
