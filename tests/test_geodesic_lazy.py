"""The geodesic backend is prepared only when a run needs a distance or a path."""

from __future__ import annotations

import json

import numpy as np
import pytest

import polarinterp.numerics.geodesics as geodesics
from polarinterp.config.load import parse_config
from polarinterp.mesh import TriMesh
from polarinterp.numerics.geodesics import SiteGeodesics, default_geodesics
from polarinterp.run import run_config


def test_site_geodesics_prepare_once_on_first_field() -> None:
    mesh = TriMesh.builtin("icosphere:2")
    calls = []

    def prepare():
        calls.append(1)
        o = default_geodesics(mesh)
        return o, o

    sg = SiteGeodesics(mesh, prepare=prepare)
    assert not sg.prepared and calls == []
    assert sg.distance(("vertex", 3), ("vertex", 3)) == 0.0  # a site to itself: free
    assert calls == []
    d = sg.distance(("vertex", 3), ("vertex", 40))
    assert d > 0.0 and sg.prepared and calls == [1]
    sg.path(("vertex", 3), ("vertex", 40))
    sg.prepare()
    assert calls == [1]
    ref = SiteGeodesics(mesh, default_geodesics(mesh)).distance(("vertex", 3), ("vertex", 40))
    assert d == ref


def test_needs_fields() -> None:
    assert not SiteGeodesics.needs_fields([], [])
    assert not SiteGeodesics.needs_fields([("loop", 0)], [("loop", 0)])
    assert SiteGeodesics.needs_fields([("loop", 0)], [("loop", 0), ("loop", 1)])
    assert SiteGeodesics.needs_fields([("vertex", 1)], [("vertex", 2)])


def _config(singularities: list[list[dict]]):
    return parse_config({
        "mesh": "torus:24", "N": 1, "frames": 4,
        "keyframes": [{"design": {"method": "prescribed", "singularities": s}}
                      for s in singularities],
        "backends": {"poisson": "scipy-direct", "geodesic": "heat-native"},
    }, source="<lazy geodesics test>")  # fmt: skip


@pytest.fixture
def prepared(monkeypatch) -> list[str]:
    """Records every geodesic backend preparation."""
    seen: list[str] = []
    real = geodesics.prepared_geodesic

    def counting(mesh, backend):
        seen.append(type(backend).__name__)
        return real(mesh, backend)

    monkeypatch.setattr(geodesics, "prepared_geodesic", counting)
    return seen


def test_run_without_sites_prepares_no_geodesics(tmp_path, prepared) -> None:
    res = run_config(_config([[], []]), output=tmp_path)
    assert prepared == []
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["timings"]["runner"]["geodesic_preparation"] < 0.05
    assert all(f["n_singularities"] == 0 for f in report["metrics"]["frames"])
    assert res.n_frames == 5


def test_run_with_sites_prepares_the_backend(tmp_path, prepared) -> None:
    pair = [{"vertex": 30, "index": 1}, {"vertex": 200, "index": -1}]
    moved = [{"vertex": 40, "index": 1}, {"vertex": 210, "index": -1}]
    run_config(_config([pair, moved]), output=tmp_path)
    assert "HeatNativeGeodesic" in prepared
    report = json.loads((tmp_path / "report.json").read_text())
    counts = [f["n_singularities"] for f in report["metrics"]["frames"]]
    assert np.all(np.array(counts) == 2), counts
