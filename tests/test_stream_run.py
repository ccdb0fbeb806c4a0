"""Streamed runs: the frames written as they come equal the in-memory run's, bit for bit.

"Today's path" is the in-memory one: a :class:`~polarinterp.run.Result` holding every
frame (``run_config`` without ``output``), its arrays (``field_arrays``) written whole by
``numpy.savez_compressed`` / ``numpy.savez``. A streamed run (``run_config(output=…)``,
what ``polarinterp run`` does) writes frame by frame; with the same frames per block the
two files must be the same bytes (entry timestamps fixed), and several blocks must agree
with one block to rounding.
"""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from polarinterp.config.load import load_config, parse_config
from polarinterp.errors import InputError
from polarinterp.run import run_config, write_outputs
from polarinterp.run.outputs import baseline_arrays, field_arrays

REPO = Path(__file__).resolve().parents[1]
FIXED = time.struct_time((2024, 1, 2, 3, 4, 5, 1, 2, 0))


@pytest.fixture
def fixed_clock(monkeypatch):
    monkeypatch.setattr(zipfile.time, "localtime", lambda *a: FIXED)


def torus_config(frames: int = 12, **output) -> object:
    """Genus 1, a ± pair crossing the generators: eq. 7, sub-edge offsets, legalisation."""
    return parse_config({
        "mesh": "torus:24", "N": 1, "frames": frames,
        "keyframes": [
            {"design": {"method": "prescribed", "singularities": [
                {"vertex": 10, "index": 1}, {"vertex": 150, "index": -1}]}},
            {"design": {"method": "prescribed", "singularities": [
                {"vertex": 80, "index": 1}, {"vertex": 230, "index": -1}]}},
        ],
        "backends": {"poisson": "scipy-direct", "geodesic": "heat"},
        "output": {"baseline_frames": True, **output},
    }, source="<torus>")  # fmt: skip


CONFIGS = {
    "example": lambda: load_config(REPO / "configs" / "example.yaml"),
    "torus": torus_config,
    "three-keyframes": lambda: load_config(REPO / "configs" / "three-keyframes.yaml"),
    "linear": lambda: load_config(REPO / "configs" / "linear.yaml"),
}


def _npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("block", [None, 3])
def test_streamed_field_npz_is_the_in_memory_file(tmp_path, fixed_clock, name, block) -> None:
    cfg = CONFIGS[name]()
    mem = run_config(cfg, frame_block=block)
    today = tmp_path / "today.npz"
    np.savez(today, **field_arrays(mem))  # the in-memory arrays, whole
    out = tmp_path / "out"
    out.mkdir()
    res = run_config(cfg, output=out, frame_block=block)
    assert (out / "field.npz").read_bytes() == today.read_bytes()
    assert res.metrics == mem.metrics
    assert [s.statuses for s in res.segments] == [s.statuses for s in mem.segments] or all(
        {k: v for k, v in a.items() if k != "matching_problem"}
        == {k: v for k, v in b.items() if k != "matching_problem"}
        for a, b in zip((s.statuses for s in res.segments), (s.statuses for s in mem.segments),
                        strict=True)
    )  # fmt: skip
    assert json.loads((out / "singularities.json").read_text()) == json.loads(
        json.dumps(__import__("polarinterp.run.outputs", fromlist=["x"]).singularities_dict(mem))
    )
    leftovers = sorted(p.name for p in out.iterdir())
    assert leftovers == sorted(
        ["field.npz", "singularities.json", "report.json"]
        + (["baseline.npz"] if name == "torus" else [])
    )  # no scratch file is left
    if name == "torus":
        base = tmp_path / "base.npz"
        np.savez(base, **baseline_arrays(mem))
        assert (out / "baseline.npz").read_bytes() == base.read_bytes()
        assert res.baseline == mem.baseline


def test_compressed_output_is_savez_compressed(tmp_path, fixed_clock) -> None:
    cfg = torus_config(compress=True)
    mem = run_config(cfg)
    today = tmp_path / "today.npz"
    np.savez_compressed(today, **field_arrays(mem))  # what every run wrote before
    out = tmp_path / "out"
    out.mkdir()
    run_config(cfg, output=out)
    assert (out / "field.npz").read_bytes() == today.read_bytes()


@pytest.mark.parametrize("name", ["torus", "three-keyframes"])
def test_blocks_agree_with_one_block_to_rounding(tmp_path, name) -> None:
    cfg = CONFIGS[name]()
    whole = run_config(cfg, frame_block=10_000)
    for block in (1, 2, 5):
        res = run_config(cfg, frame_block=block)
        d = np.angle(np.exp(1j * (res.angles - whole.angles)))
        assert np.abs(d).max() < 1e-12, block
        assert np.abs(res.magnitudes - whole.magnitudes).max() < 1e-14
        assert np.array_equal(res.vertex_indices, whole.vertex_indices)
        assert np.array_equal(res.generator_indices, whole.generator_indices)
        assert res.metrics["singularities_match"] == whole.metrics["singularities_match"]
        assert res.metrics["mismatched_frames"] == whole.metrics["mismatched_frames"]
        for a, b in zip(res.segments, whole.segments, strict=True):
            assert np.abs(a.psi_f - b.psi_f).max() < 1e-10  # kept: a memory run
            sa, sb = a.statuses["detail_interpolator"], b.statuses["detail_interpolator"]
            assert abs(sa["objective"] - sb["objective"]) <= 1e-9 * max(1.0, sb["objective"])
            la, lb = sa.get("legalization") or {}, sb.get("legalization") or {}
            assert la.get("corrected_frames") == lb.get("corrected_frames")


def test_float32_output_halves_the_frames(tmp_path) -> None:
    cfg64, cfg32 = torus_config(), torus_config(dtype="float32")
    outs = []
    for cfg in (cfg64, cfg32):
        out = tmp_path / cfg.output.dtype
        out.mkdir()
        run_config(cfg, output=out)
        outs.append(out)
    a, b = _npz(outs[0] / "field.npz"), _npz(outs[1] / "field.npz")
    for key in ("vectors", "magnitudes"):
        assert b[key].dtype == np.float32 and a[key].dtype == np.float64
        assert np.array_equal(b[key], a[key].astype(np.float32))  # rounded once
    for key in ("V", "F", "N", "times"):
        assert b[key].dtype == a[key].dtype and np.array_equal(b[key], a[key])
    frames = {k: a[k].nbytes for k in ("vectors", "magnitudes")}
    size = [(o / "field.npz").stat().st_size for o in outs]
    assert size[0] - size[1] == pytest.approx(sum(frames.values()) / 2, rel=0.01)
    assert _npz(outs[1] / "baseline.npz")["vectors"].dtype == np.float32
    # a float32 run output is still a field file (one frame as a keyframe, render)
    from polarinterp.io.field_npz import read_field_npz
    from polarinterp.render.inputs import read_frames_npz

    assert read_field_npz(outs[1] / "field.npz", frame=3).vectors.shape == (a["F"].shape[0], 3)
    assert read_frames_npz(outs[1] / "field.npz")["vectors"].shape == a["vectors"].shape


def test_streamed_result_reads_its_frames_back(tmp_path) -> None:
    cfg = torus_config()
    mem = run_config(cfg)
    out = tmp_path / "out"
    out.mkdir()
    res = run_config(cfg, output=out, frame_block=4)
    assert res.output == out
    d = np.angle(np.exp(1j * (res.frame_angles(2, 5) - mem.angles[2:5])))
    assert np.abs(d).max() < 1e-12  # atan2 of the stored vectors
    assert np.array_equal(res.frame_magnitudes(0, 13), mem.magnitudes)
    assert np.abs(np.angle(np.exp(1j * (res.field(-1).angles - mem.angles[-1])))).max() < 1e-12
    seg = res.segments[0]
    assert np.abs(np.angle(np.exp(1j * (np.asarray(seg.angles) - mem.angles)))).max() < 1e-12
    assert seg.stages["detail_interpolator"].psi_f is None  # summaries only
    assert seg.stages["reconstructor"].vectors is None
    assert seg.stages["reconstructor"].residual.shape == (13,)
    with pytest.raises(InputError, match="not kept"):
        seg.psi_f  # noqa: B018
    np.testing.assert_array_equal(seg.psi_v, mem.segments[0].psi_v)  # O(n|V|): kept
    with pytest.raises(InputError, match="streamed"):
        write_outputs(res, tmp_path)
    report = json.loads((out / "report.json").read_text())
    assert report["memory"]["frames"] == "streamed" and report["memory"]["frame_block"] == 4


def test_metrics_only_run_keeps_no_frames() -> None:
    cfg = torus_config()
    mem = run_config(cfg)
    res = run_config(cfg, keep_frames=False, frame_block=3)
    assert res.metrics["mismatched_frames"] == mem.metrics["mismatched_frames"]
    assert res.metrics["per_step_mean"] == pytest.approx(mem.metrics["per_step_mean"], abs=1e-12)
    with pytest.raises(InputError, match="kept no frames"):
        res.angles  # noqa: B018
    with pytest.raises(InputError, match="kept no frames"):
        write_outputs(res, ".")


def test_a_failed_streamed_run_leaves_no_scratch(tmp_path, monkeypatch) -> None:
    from polarinterp.run import frame_metrics

    def boom(self, *a):
        raise InputError("stop here")

    monkeypatch.setattr(frame_metrics.FrameMetrics, "put", boom)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(InputError, match="stop here"):
        run_config(torus_config(), output=out, frame_block=2)
    assert [p.name for p in out.iterdir() if p.name != "field.npz"] == []  # no spool, no phi
