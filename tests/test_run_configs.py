"""Every shipped config in ``configs/`` validates and runs, with the quality metrics.

Configs on the shared meshes (``../../shared/meshes`` relative to ``configs/``) skip when
that folder is absent.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import skip_if_config_needs_shared

from polarinterp.config import load_config, resolve
from polarinterp.registry import get_plugin_manager
from polarinterp.run import run_config

CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.yaml"))
#: Shipped configs whose (built-in) mesh is made smaller for the suite: {file: mesh options}.
SMALLER = {"amg.yaml": {"resolution": 3}, "large.yaml": {"nu": 48}}
#: Configs that reproduce a method other than the defaults on purpose: the paper's literal
#: splatting (snapping only: the field moves in jumps, docs/continuity.md) and the linear
#: baseline. Their problems are checked with the default stages instead.
NOT_DEFAULT_METHOD = {"paper.yaml", "linear.yaml"}


@pytest.fixture(scope="module")
def pm():
    return get_plugin_manager(autoload=False)


def test_configs_are_shipped() -> None:
    names = {p.name for p in CONFIGS}
    assert {
        "paper.yaml",
        "fast.yaml",
        "milp.yaml",
        "amg.yaml",
        "sync-sdp.yaml",
        "sync-eigen.yaml",
        "example.yaml",
        "bumpy.yaml",
        "lilium.yaml",
        "linear.yaml",
    } <= names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_config_validates_and_runs(path: Path, pm) -> None:
    skip_if_config_needs_shared(path)
    cfg = load_config(path)
    resolved = resolve(cfg, pm)
    assert resolved.missing_stages == []
    if path.name in SMALLER:
        cfg = cfg.model_copy(
            update={
                "mesh": cfg.mesh.model_copy(
                    update={"options": dict(cfg.mesh.options, **SMALLER[path.name])}
                )
            }
        )
    res = run_config(cfg, pm=pm, baseline=False)
    m = res.metrics
    assert m["singularities_match"], m["mismatched_frames"]
    assert m["index_theorem"]
    assert m["keyframe_error"] < 1e-6 and m["reproduction_error"] < 1e-6
    if path.name not in NOT_DEFAULT_METHOD:  # continuity in time (docs/continuity.md)
        assert m["spike_ratio"] <= 3.0, m["per_step_mean"]
    for kind, s in resolved.stages.items():
        if resolved.pipeline == "polar":
            assert res.stage_times[kind]["name"] == s.name


def test_paper_config_uses_the_papers_choices(pm) -> None:
    r = resolve(load_config(next(p for p in CONFIGS if p.name == "paper.yaml")), pm)
    chosen = {k: s.name for k, s in r.stages.items()}
    assert chosen["matcher"] == "milp" and r.stages["matcher"].backend.name == "highs-milp"
    assert chosen["boundary_optimizer"] == "cg" and chosen["detail_interpolator"] == "cg"
    assert chosen["generator_solver"] == "greedy" and chosen["reconstructor"] == "lsq"
    assert chosen["synchronizer"] == "sdp" and r.stages["splatter"].options["spread"] is False
    assert r.stages["splatter"].options["pace"] == "arc"


@pytest.mark.parametrize("name", sorted(NOT_DEFAULT_METHOD))
def test_config_problem_is_continuous_with_the_default_stages(name: str, pm) -> None:
    from polarinterp.config.models import StagesConfig

    cfg = load_config(next(p for p in CONFIGS if p.name == name))
    res = run_config(
        cfg.model_copy(update={"pipeline": "polar", "stages": StagesConfig()}),
        pm=pm,
        baseline=False,
    )
    assert res.metrics["singularities_match"] and res.metrics["spike_ratio"] <= 3.0
