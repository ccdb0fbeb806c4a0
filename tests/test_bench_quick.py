"""Smoke test of ``benchmarks/fig16.py``: one tiny case in-process (no timing assertions)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "fig16.py"


def _load_fig16():
    spec = importlib.util.spec_from_file_location("fig16_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_fig16_tiny_case_runs():
    fig16 = _load_fig16()
    spec = fig16.CaseSpec("tiny", "icosphere:2", 1, {"auto": [(2, 1)]}, {"auto": [(2, 1)]})
    case = fig16.make_case(spec, "fast", 2)
    res = fig16.run_once(case)
    assert set(fig16.OUR_COLUMNS) <= set(res["cols"])
    assert all(v >= -1e-6 for v in res["cols"].values())
    assert res["total"] > 0
    seg = res["segments"][0]
    assert seg.angles.shape == (3, case.F.shape[0])
    q = fig16.check_result(case, res)
    assert q["singular_vertices_0"] == 2 and q["singular_vertices_n"] == 2
