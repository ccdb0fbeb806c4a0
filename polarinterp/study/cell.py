"""Running one cell: its runs (warm-up and timed repeats) on the process's prepared meshes.

A :class:`CellJob` is plain data (it travels to a Dask worker and into its executor
process). :class:`CellRunner` is the per-process state — the :class:`MeshCache`, the
meshes already warmed up, one plugin manager — and :meth:`CellRunner.run` executes a job
the way ``polarinterp run`` does (:func:`polarinterp.config.resolve` on the worker, the
fingerprint checked against the driver's, :func:`polarinterp.run.run_config` with the
cache as ``mesh_factory``, :func:`polarinterp.run.build_report`) and emits one row per
run as soon as it finishes. The peak resident memory of each run is measured by resetting
the kernel's high-water mark (``/proc/self/clear_refs``) before it; where that is not
possible the column holds the process's peak so far (``peak_rss_scope``).
"""

from __future__ import annotations

import datetime as dt
import gc
import resource
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from polarinterp.errors import PolarInterpError
from polarinterp.study.cache import MeshCache
from polarinterp.study.rows import environment, failure_row, process_columns, run_row

__all__ = ["CellJob", "CellRunner", "FingerprintMismatchError", "peak_rss"]

Emit = Callable[[str, Any], None]


class FingerprintMismatchError(PolarInterpError):
    """The worker resolves a cell to another run than the driver (other package versions)."""


@dataclass
class CellJob:
    """One cell to run (plain data).

    Attributes
    ----------
    study : str
    index : int
    fingerprint : str
        The driver's ``resolved.fingerprint()``; the worker must resolve to the same.
    config : dict
        The cell's run config (absolute paths).
    values : dict
        Axis key → its column value (:meth:`polarinterp.study.expand.Axis.column`).
    group : str
        Mesh and Poisson backend (the warm-up key).
    repeats : int
    warmup : {"mesh", "cell", "none"}
    cache_meshes : int
    keep_outputs : bool
    """

    study: str
    index: int
    fingerprint: str
    config: dict[str, Any]
    values: dict[str, str]
    group: str
    repeats: int
    warmup: str = "mesh"
    cache_meshes: int = 4
    keep_outputs: bool = False

    def as_dict(self) -> dict[str, Any]:
        """Plain data."""
        return asdict(self)


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def peak_rss(reset: bool) -> float:
    """Peak resident memory in MiB: since the reset (``VmHWM``) or of the process."""
    if reset:
        try:
            with open("/proc/self/status", encoding="ascii") as fh:
                for line in fh:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) / 1024.0
        except OSError:
            pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class CellRunner:
    """The state a process keeps between cells (mesh cache, warmed meshes, plugins).

    Parameters
    ----------
    cache_meshes : int
    where : str
        Names the process in the rows' ``worker`` column (a Dask worker's address).
    """

    def __init__(self, cache_meshes: int = 4, where: str = "local") -> None:
        from polarinterp.registry import get_plugin_manager

        self.cache = MeshCache(cache_meshes)
        self.warmed: set[str] = set()
        self.pm = get_plugin_manager()
        self.where = where

    def _common(self, job: CellJob) -> dict[str, Any]:
        return {
            "study": job.study,
            "cell": job.index,
            "fingerprint": job.fingerprint,
            **job.values,
            "worker": self.where,
            **process_columns(),
            **environment(),
        }

    def run(self, job: CellJob, emit: Emit) -> None:
        """Run ``job``; ``emit("row", row)`` after every run, ``emit("files", {name: bytes})``
        with the outputs of the last run when ``keep_outputs``. Never raises for a failing
        cell: the failure is a row."""
        from polarinterp.config import parse_config, resolve
        from polarinterp.run import build_report, run_config

        self.cache.resize(job.cache_meshes)
        common = self._common(job)
        try:
            resolved = resolve(parse_config(job.config, source=f"cell {job.index}"), self.pm)
            if resolved.fingerprint() != job.fingerprint:
                raise FingerprintMismatchError(
                    f"this worker resolves cell {job.index} to fingerprint "
                    f"{resolved.fingerprint()[:12]}, the driver to {job.fingerprint[:12]} "
                    "(different package or plugin versions?)"
                )
        except Exception as err:  # recorded as the cell's result
            emit("row", {**common, "repeat": 0, "timed": True, **failure_row(err)})
            return
        runs: list[int] = []
        if job.warmup == "cell" or (job.warmup == "mesh" and job.group not in self.warmed):
            runs.append(-1)
        runs += list(range(job.repeats))
        for r in runs:
            # The last run's mesh and its factorisations (C memory) sit in reference cycles
            # until the cycle collector runs: collected now, before the clock and the peak
            # reset, so that neither a run's time nor its peak RSS includes the last one's.
            gc.collect()
            started = dt.datetime.now(dt.timezone.utc).isoformat(timespec="milliseconds")
            exact = _reset_peak()
            self.cache.last = None
            t0 = time.perf_counter()
            try:
                keep = bool(job.keep_outputs and r == runs[-1])  # frames only to write them
                # no background factorisations: the study's workers use every core
                res = run_config(resolved, pm=self.pm, mesh_factory=self.cache.get,
                                 keep_frames=keep, prefetch=False)  # fmt: skip
                report = build_report(res)
            except Exception as err:  # recorded; the cell stops here
                emit("row", {**common, "repeat": r, "timed": r >= 0, "started": started,
                             "seconds.attempt": time.perf_counter() - t0,
                             **failure_row(err)})
                return
            look = self.cache.last
            self.warmed.add(job.group)
            emit("row", {
                **common,
                "repeat": r,
                "timed": r >= 0,
                "started": started,
                "phase": "warm" if look is not None and look.hit else "cold",
                "mesh_cache": ("off" if self.cache.size == 0 else
                               "hit" if look is not None and look.hit else "miss"),
                "mesh_key": look.key if look is not None else None,
                "cached_objects": look.cached_objects if look is not None else 0,
                "peak_rss_mib": peak_rss(exact),
                "peak_rss_scope": "run" if exact else "process",
                **run_row(report),
                **job.values,  # the axes' own columns win over the report's
            })
            if job.keep_outputs and r == runs[-1]:
                emit("files", _outputs(res))
            del res, report


def _outputs(res: Any) -> dict[str, bytes]:
    """``field.npz``, ``singularities.json`` and ``report.json`` of a result, as bytes."""
    from polarinterp.run import write_outputs

    with tempfile.TemporaryDirectory(prefix="polarinterp-cell-") as tmp:
        paths = write_outputs(res, tmp)
        return {Path(p).name: Path(p).read_bytes() for p in paths}
