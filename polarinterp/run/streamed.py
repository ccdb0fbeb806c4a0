"""What :func:`polarinterp.run.run_config` does around :func:`~polarinterp.run.run_stages`.

Before the stages, :func:`frame_sinks` decides where the frames go (by ``mode``):

============  ==================================================================
mode          frames
============  ==================================================================
``memory``    a :class:`~polarinterp.run.frames.MemoryFrames` (``Result.angles`` …;
              per-frame stage results kept): the Python API's result
``streamed``  ``field.npz`` (and ``frames/*.rawfield``) in the output directory, as
              each frame is final (a large ``field.npz`` written on a background
              thread, :mod:`polarinterp.run.background_sink`); the result reads them
              back on demand
``none``      nowhere (metrics only: a study's cell)
============  ==================================================================

and the metrics (:class:`~polarinterp.run.frame_metrics.FrameMetrics`) take every frame
on the way. After them, :func:`finish_run` completes the metrics, runs the linear
baseline frame by frame (its metrics, and ``baseline.npz`` when asked), writes
``singularities.json`` and ``report.json`` (streamed), and fills ``Result.step_times``
and ``Result.memory``.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.run.frame_pass import FramePlan
from polarinterp.run.result import Result
from polarinterp.run.timing import Clock

__all__ = ["FrameSinks", "finish_run", "frame_sinks"]


@dataclass
class FrameSinks:
    """The sinks, store and plan of one run (:func:`frame_sinks`)."""

    mode: str
    sinks: list[Any]
    store: Any
    plan: FramePlan
    metrics: Any
    out: Path | None = None
    writers: list[Any] = field(default_factory=list)


@contextlib.contextmanager
def frame_sinks(
    res: Result, mode: str, out: Path | None, *, rawfield: bool | None = None, block: int
) -> Iterator[FrameSinks]:
    """The frame sinks of a run of ``mode`` (see the module notes).

    On an exception the output writers are aborted (their scratch files removed; the
    output directory itself is the caller's, :func:`~polarinterp.io.atomic.atomic_output_dir`).
    """
    from polarinterp.run.background_sink import BackgroundSink, write_in_background
    from polarinterp.run.frame_metrics import FrameMetrics
    from polarinterp.run.frames import FileFrames, MemoryFrames, NoFrames
    from polarinterp.run.outputs import DTYPES, FrameNpzWriter, RawfieldWriter, output_options

    mesh = res.mesh
    metrics = FrameMetrics(mesh, res.N, res.times, res.keyframe_frames, res.keyframes)
    sinks: list[Any] = [metrics]
    writers: list[Any] = []
    with contextlib.ExitStack() as stack:
        try:  # from the first writer on: any failure aborts the writers made so far
            if mode == "streamed":
                assert out is not None
                opts = output_options(res, rawfield=rawfield)
                writers.append(FrameNpzWriter(out / "field.npz", mesh, res.N, res.times,
                                              dtype=opts["dtype"],
                                              compress=opts["compress"]))  # fmt: skip
                itemsize = np.dtype(DTYPES[opts["dtype"]]).itemsize
                if write_in_background(res.n_frames, mesh.n_faces, itemsize):
                    writers[-1] = BackgroundSink(writers[-1])  # written on a second core
                if opts["rawfield"]:  # text, formatted holding the GIL: in line
                    writers.append(RawfieldWriter(out / "frames", mesh, res.N))
                store: Any = FileFrames(out / "field.npz", mesh, res.n_frames)
                plan = FramePlan(block=block, keep=False, scratch=out)
            elif mode == "memory":
                store = MemoryFrames(res.n_frames, mesh.n_faces)
                sinks.append(store)
                plan = FramePlan(block=block, keep=True)
            else:
                store = NoFrames(
                    res.n_frames,
                    "this run kept no frames (keep_frames=False): run with keep_frames=True "
                    "or with an output directory",
                )
                scratch = Path(
                    stack.enter_context(tempfile.TemporaryDirectory(prefix="polarinterp-"))
                )
                plan = FramePlan(block=block, keep=False, scratch=scratch)
            store.n_faces = mesh.n_faces
            sinks += writers
            yield FrameSinks(mode, sinks, store, plan, metrics, out, writers)
        except BaseException as exc:
            _abort_all(writers, exc)
            raise
        res.frames = store


def _abort_all(writers: list[Any], exc: BaseException) -> None:
    """Abort every writer, even when one's abort fails (each failure is noted on the
    run's own error, ``exc``, which is what propagates)."""
    for w in writers:
        abort = getattr(w, "abort", None)
        if not callable(abort):
            continue
        try:
            abort()
        except BaseException as err:  # noted on exc; the other writers still abort
            msg = f"while aborting {w.label}: {type(err).__name__}: {err}"
            add_note = getattr(exc, "add_note", None)  # Python >= 3.11
            if callable(add_note):
                add_note(msg)
            else:
                warnings.warn(msg, RuntimeWarning, stacklevel=2)


def finish_run(
    res: Result,
    fs: FrameSinks,
    clock: Clock,
    progress: Any,
    *,
    estimate: Any,
    baseline: bool,
    baseline_frames: bool | None,
    t_start: float,
) -> None:
    """Metrics, baseline, the remaining files, timings and memory (module notes)."""
    from polarinterp.run.frame_metrics import BaselineMetrics
    from polarinterp.run.memory import memory_report
    from polarinterp.run.outputs import singularities_dict, write_json
    from polarinterp.run.report import build_report, timings_dict
    from polarinterp.usage import recording

    setup = res.setup_times
    with recording(res.usage, "metrics"):
        t = time.perf_counter()
        rep = max((s.reproduction_error for s in res.segments), default=0.0)
        res.metrics = fs.metrics.result(rep, res.forced_generator_changes)
        setup["metrics"] = clock.seconds.pop("metrics", 0.0) + time.perf_counter() - t
        if baseline:
            t = time.perf_counter()
            res.baseline = _baseline(res, fs, clock, progress, baseline_frames, BaselineMetrics)
            setup["baseline"] = time.perf_counter() - t - clock.seconds.get(
                "output.baseline.npz", 0.0
            )
    if fs.out is not None:
        res.output = fs.out
        with clock("output.singularities.json"):
            write_json(fs.out / "singularities.json", singularities_dict(res))
    res.memory.update(memory_report(res, estimate, fs))
    res.step_times = dict(clock.seconds)
    res.wall_time = time.perf_counter() - t_start
    if fs.out is not None:
        t = time.perf_counter()
        report = build_report(res)
        res.step_times["output.report.json"] = time.perf_counter() - t
        res.wall_time = time.perf_counter() - t_start
        report["timings"] = timings_dict(res)  # with the report's own building
        write_json(fs.out / "report.json", report)


def _baseline(
    res: Result, fs: FrameSinks, clock: Clock, progress: Any, baseline_frames: bool | None,
    metrics_cls: Any,
) -> list[dict[str, Any]]:
    """The linear baseline's metrics per segment, frame by frame; ``baseline.npz`` too."""
    from polarinterp.run.outputs import _baseline_frames, output_options, write_baseline_npz

    ms = [metrics_cls(res.mesh, res.keyframes[s], res.keyframes[s + 1])
          for s in range(len(res.segments))]  # fmt: skip
    opts = output_options(res, baseline_frames=baseline_frames)
    block = fs.plan.block  # the run's frames per block: its working memory, again
    if fs.out is not None and opts["baseline_frames"]:
        spent = write_baseline_npz(res, fs.out / "baseline.npz", dtype=opts["dtype"],
                                   compress=opts["compress"], metrics=ms, block=block)  # fmt: skip
        clock.add("output.baseline.npz", spent)
    else:
        powers: dict[int, Any] = {}
        for s, seg in enumerate(res.segments):
            n = seg.last - seg.first
            progress.frame("baseline", seg.first, res.n_frames)
            for k0 in range(0, n + 1, block):
                k1 = min(n + 1, k0 + block)
                a, m = _baseline_frames(res, s, k0, k1, powers)
                ms[s].put(k0, a, m)
    progress.frame("baseline", res.n_frames, res.n_frames)
    return [
        dict(m.result(), first_frame=seg.first, last_frame=seg.last)
        for m, seg in zip(ms, res.segments, strict=True)
    ]
