"""Memory that does not grow with ``n·|F|``, timings that account for the run, ``--profile``.

Peak RSS in a test is not reliable; the allocations numpy makes are (``tracemalloc`` sees
every array buffer). A short and a 40-frame run of the same streamed config are compared,
both with blocks of 2 frames; the short one has 6 frames so that it too has blocks of two
interior frames (a 2-frame run's blocks hold at most one: half the per-block work
memory, which would pass for growth). The bounds are stated per test.
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from polarinterp.cli import main
from polarinterp.config.load import parse_config
from polarinterp.run import run_config
from polarinterp.run.progress import NullProgress

MESH = "torus:128"  # |F| = 16384, |V| = 8192, genus 1
N_SHORT, N_LONG = 6, 40


def config(frames: int):
    return parse_config({
        "mesh": MESH, "N": 1, "frames": frames,
        "keyframes": [
            {"design": {"method": "prescribed", "singularities": [
                {"vertex": 500, "index": 1}, {"vertex": 3000, "index": -1}]}},
            {"design": {"method": "prescribed", "singularities": [
                {"vertex": 5000, "index": 1}, {"vertex": 7500, "index": -1}]}},
        ],
        # no legalisation: its local patches' size depends on the frame, not on n
        "stages": {"detail_interpolator": {"name": "closed", "options": {"legalize": False}}},
        "backends": {"poisson": "scipy-direct", "geodesic": "heat"},
    }, source="<memory test>")  # fmt: skip


class PhaseProbe(NullProgress):
    """Marks the start of the per-frame stages (the runner's first "reconstruction" frame):
    records the traced memory and the peak so far, then resets the peak."""

    def __init__(self) -> None:
        self.at: tuple[int, int] | None = None

    def frame(self, what: str, k: int, total: int) -> None:
        if what == "reconstruction" and self.at is None:
            self.at = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()


def traced(frames: int, tmp: Path) -> dict[str, int]:
    """Traced bytes of one streamed run: its peak, and the per-frame phase's peak above the
    memory at the phase's start."""
    out = tmp / f"out{frames}"
    out.mkdir()
    probe = PhaseProbe()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        res = run_config(config(frames), output=out, frame_block=2, progress=probe)
        _, phase_peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert res.n_frames == frames + 1 and probe.at is not None
    start, before = probe.at
    return {"phase": phase_peak - start, "run": max(before, phase_peak) - base}


@pytest.fixture(scope="module")
def growth(tmp_path_factory) -> dict[str, float]:
    tmp = tmp_path_factory.mktemp("mem")
    run_config(config(N_SHORT), frame_block=2)  # imports, caches: not the runs' own
    a, b = traced(N_SHORT, tmp), traced(N_LONG, tmp)
    return {k: (b[k] - a[k]) / (N_LONG - N_SHORT) for k in ("phase", "run")}


def test_no_frames_by_faces_array_in_the_per_frame_stages(growth) -> None:
    """From the first reconstruction to the written report, 34 more frames may add O(n)
    Python objects (a metrics row per frame, the synchronisation chain's (n+1)² matrix;
    ~0.5 kB per frame measured) but no array of (n+1, |F|): one float64 such array adds
    8·|F| bytes per frame (131 kB here); the bound is a quarter of that."""
    n_faces = 16384
    assert growth["phase"] < 8 * n_faces / 4, growth


def test_whole_run_grows_by_per_vertex_arrays_only(growth) -> None:
    """The whole run (eq. 6's potentials, the indices and the stages' (n+1, |V|) work
    arrays included) grows by at most 80 B per vertex and frame (measured ~65: about
    eight float64 or int64 (n+1, |V|) arrays at the peak). Keeping the frames costs
    ~280 B per vertex and frame (angles, magnitudes, ψ_f, the reconstructed vectors,
    ``vectors``; the in-memory run) — far above the bound."""
    n_vertices = 8192
    assert growth["run"] < 80 * n_vertices, growth


def test_memory_run_does_grow(tmp_path) -> None:
    """The bound above separates: keeping every frame in memory exceeds it."""
    run_config(config(N_SHORT), frame_block=2)  # imports, caches: not the runs' own
    tracemalloc.start()
    try:
        peaks = []
        for frames in (N_SHORT, 16):
            # a run's mesh and factors are freed by the cycle collector; collected before
            # and not during a run, each run's peak is its own (else a collection that
            # happens to fall in one run and not the other moves the peaks by ~24 MB)
            gc.collect()
            gc.disable()
            try:
                tracemalloc.reset_peak()
                base = tracemalloc.get_traced_memory()[0]
                run_config(config(frames), frame_block=2)
                peaks.append(tracemalloc.get_traced_memory()[1] - base)
            finally:
                gc.enable()
    finally:
        tracemalloc.stop()
    assert (peaks[1] - peaks[0]) / (16 - N_SHORT) > 80 * 8192


def _accounted(t: dict) -> float:
    return (
        sum(t["startup"].values()) + sum(t["setup"].values()) + sum(t["runner"].values())
        + sum(t["output"].values()) + sum(v["seconds"] for v in t["stages"].values())
    )  # fmt: skip


def test_report_timings_sum_to_the_total(tmp_path) -> None:
    """``polarinterp run`` in a fresh process: start-up, setup, stages, the runner's own
    steps and the files add up to ``timings.total`` within 5 %, and the total is the
    process's wall time up to the report (interpreter start included)."""
    out = tmp_path / "out"
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "mesh: torus:48\nN: 1\nframes: 30\nkeyframes:\n"
        "  - design: {method: prescribed, singularities: [{vertex: 40, index: 1}, "
        "{vertex: 500, index: -1}]}\n"
        "  - design: {method: prescribed, singularities: [{vertex: 700, index: 1}, "
        "{vertex: 1100, index: -1}]}\n"
        "output: {baseline_frames: true, rawfield: true}\n"
    )
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    proc = subprocess.run([sys.executable, "-m", "polarinterp", "run", str(cfg), "-o", str(out),
                           "-q"], capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    t = json.loads((out / "report.json").read_text())["timings"]
    assert {"process", "imports"} <= set(t["startup"])
    assert {"field.npz", "baseline.npz", "rawfield", "singularities.json",
            "report.json"} <= set(t["output"])  # fmt: skip
    assert {"geodesic_preparation", "matching_problem", "connection"} <= set(t["runner"])
    assert abs(_accounted(t) - t["total"]) <= 0.05 * t["total"], t
    assert t["unaccounted"] == pytest.approx(t["total"] - _accounted(t), abs=1e-9)


def test_in_process_timings_sum_to_the_total(tmp_path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    res = run_config(config(6), output=out, frame_block=2)
    t = json.loads((out / "report.json").read_text())["timings"]
    assert t["startup"] == {} and t["total"] == pytest.approx(res.wall_time)
    assert abs(_accounted(t) - t["total"]) <= 0.05 * t["total"], t
    assert t["stages"]["reconstructor"]["calls"] == 4  # one call per block of 2 frames


def test_report_memory_section(tmp_path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    res = run_config(config(3), output=out)
    mem = json.loads((out / "report.json").read_text())["memory"]
    assert mem["peak_rss_bytes"] > 50 << 20 and mem["estimate_bytes"] > 0
    assert mem["frames"] == "streamed" and mem["frame_block"] >= 4
    names = [a["name"] for a in mem["largest_arrays"]]
    assert "boundary_optimizer.psi_v" in names
    per_frame = ("reconstructor.vectors", "detail_interpolator.psi_f")
    assert not any(n.startswith(per_frame) for n in names)
    sizes = [a["bytes"] for a in mem["largest_arrays"]]
    assert sizes == sorted(sizes, reverse=True)
    res.memory["factors"] = {"laplacian": 123}  # other parts add keys
    from polarinterp.run import build_report

    assert build_report(res)["memory"]["factors"] == {"laplacian": 123}


@pytest.mark.parametrize("pyinstrument", [True, False])
def test_profile_is_written_into_the_output(tmp_path, monkeypatch, pyinstrument) -> None:
    if pyinstrument:
        pytest.importorskip("pyinstrument")
    else:
        monkeypatch.setitem(sys.modules, "pyinstrument", None)  # as if not installed
    out = tmp_path / "out"
    assert main(["run", "--example", "-o", str(out), "-q", "--profile"]) == 0
    names = sorted(p.name for p in out.iterdir())
    want = "profile.html" if pyinstrument else "profile.txt"
    assert names == sorted([".polarinterp", "field.npz", "report.json", "singularities.json", want])
    text = (out / want).read_text()
    assert "run_stages" in text and ("pyinstrument" in text.lower() if pyinstrument
                                     else "cumulative" in text)  # fmt: skip
    assert np.load(out / "field.npz")["vectors"].shape[0] == 11
