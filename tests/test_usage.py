"""What uses what: ``report.json`` says which backends each stage called, and how often."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from polarinterp import usage
from polarinterp.usage import UsageRecorder, note, recording, scope

pytest.importorskip("polarinterp.plugins")

REPO = Path(__file__).resolve().parents[1]


def test_recorder_scopes_and_noop_outside() -> None:
    note("lp", "x", "solve")  # nothing is recording: no effect, no error
    rec = UsageRecorder()
    with recording(rec):
        note("poisson", "a", "prepare")
        with scope("matcher"):
            note("lp", "b", "solve")
            note("lp", "b", "solve")
            with scope("inner"):
                note("sdp", "c", "solve")
            note("poisson", "a", "solve")
        note("poisson", "a", "columns", 5)
    assert usage.active() is None
    assert rec.uses("setup") == [{"kind": "poisson", "name": "a",
                                  "calls": {"columns": 5, "prepare": 1}}]
    assert rec.uses("matcher") == [
        {"kind": "poisson", "name": "a", "calls": {"solve": 1}},
        {"kind": "lp", "name": "b", "calls": {"solve": 2}},
    ]
    assert rec.uses("inner") == [{"kind": "sdp", "name": "c", "calls": {"solve": 1}}]
    assert rec.uses("nobody") == []


def test_backend_base_classes_count_their_calls() -> None:
    from polarinterp.backends.geodesic_dijkstra import DijkstraGeodesic
    from polarinterp.backends.poisson_scipy import ScipyDirect

    from polarinterp.testing import flat_grid_mesh, poisson_case

    case = poisson_case(n=6, k=3)
    V, F = flat_grid_mesh(5)
    rec = UsageRecorder("test")
    with recording(rec):
        prepared = ScipyDirect().prepare(case.A, pin=case.pin)
        prepared.solve(case.B)
        prepared.solve(case.B[:, 0])
        geo = DijkstraGeodesic().prepare(V, F)
        geo.distances(0)
        geo.distance_matrix([0, 1], [3, 4])
        geo.path(0, 24)
    calls = {(u["kind"], u["name"]): u["calls"] for u in rec.uses("test")}
    assert calls[("poisson", "scipy-direct")] == {"prepare": 1, "solve": 2, "columns": 4}
    assert calls[("geodesic", "dijkstra")] == {"prepare": 1, "distances": 1,
                                               "distance_matrix": 1, "path": 1}


def test_report_lists_the_backends_each_stage_called() -> None:
    from polarinterp.run import run_config
    from polarinterp.run.report import build_report

    res = run_config(REPO / "configs" / "example.yaml")
    report = build_report(res)
    stages = report["plugins"]["stages"]
    st = report["statuses"][0]
    # one LP per segment for the lp matcher, one path per transfer for the splatter
    assert stages["matcher"]["uses"] == [{"kind": "lp", "name": "highs-lp", "calls": {"solve": 1}}]
    spl = {u["kind"]: u for u in stages["splatter"]["uses"]}
    assert spl["geodesic"] == {
        "kind": "geodesic", "name": "heat", "calls": {"path": st["splatter"]["paths"]}
    }
    # pace: field solves the face Laplacian once per distinct path edge (crossing_rotation)
    from polarinterp.numerics.subedge import path_edges

    paths = res.segments[0].stages["splatter"].paths
    distinct = np.unique(np.concatenate([path_edges(res.mesh, p) for p in paths]))
    assert spl["poisson"]["name"] == "scipy-direct"
    assert spl["poisson"]["calls"]["columns"] == distinct[distinct >= 0].size > 0
    # the preprocessor solves Δ0 ψ_v = d0ᵀθ once per keyframe through the run's Poisson backend
    pre = {u["kind"]: u for u in stages["preprocessor"]["uses"]}
    assert pre["poisson"]["name"] == "scipy-direct"
    assert pre["poisson"]["calls"]["solve"] >= 2
    assert stages["magnitude_interpolator"]["uses"] == []
    other = report["plugins"]["other_uses"]
    assert {"setup", "matching_problem"} <= set(other)
    [geo] = other["matching_problem"]
    n_sites = len(res.segments[0].stages["matching_problem"].sources) + len(
        res.segments[0].stages["matching_problem"].targets)
    assert geo["name"] == "heat" and geo["calls"]["prepare"] == 1
    assert 1 <= geo["calls"]["distances"] <= n_sites
    # every backend call of the run is attributed to exactly one scope
    assert set(res.usage.counts) <= set(stages) | set(other)


def test_the_python_api_records_usage_too() -> None:
    from polarinterp.field.design import design_smoothest
    from polarinterp.mesh import TriMesh
    from polarinterp.run import interpolate

    mesh = TriMesh.builtin("disk:6")
    f0 = design_smoothest(mesh, 1, seed=0)
    f1 = design_smoothest(mesh, 1, align={0: 0.5}, seed=0)
    res = interpolate(mesh, f0, f1, 3, stages={"matcher": "flow", "synchronizer": "sdp"},
                      backends={"geodesic": "dijkstra"})
    assert res.usage.uses("matcher") == []  # min-cost flow needs no backend
    [sdp] = res.usage.uses("synchronizer")
    assert (sdp["kind"], sdp["calls"]) == ("sdp", {"solve": 1})
    assert np.isfinite(res.angles).all()
