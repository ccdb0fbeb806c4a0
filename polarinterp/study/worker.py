"""The Dask task of a study: run one cell in this worker's executor process.

:func:`run_cell_task` is what the driver submits; it runs on any Dask worker that has
polarinterp installed (a :class:`distributed.LocalCluster`, ``dask worker`` processes,
dask-jobqueue or Kubernetes workers) and needs nothing registered beforehand. Each
worker process keeps one :class:`~polarinterp.study.executor.Executor` (so one mesh
cache) for its lifetime. A failing cell or a timeout is a row, never an exception; an
executor that dies under a cell (out of memory, a crash in native code) raises
:class:`~polarinterp.study.executor.ExecutorDiedError`, so that attempt is lost like one on
a dead worker and Dask runs the task again (``retries``) with a fresh executor.
"""

from __future__ import annotations

import atexit
import threading
from typing import Any

from polarinterp.study.executor import Executor
from polarinterp.study.rows import environment, failure_row, process_columns

__all__ = ["EVENT_TOPIC", "run_cell_task", "shutdown_executor"]

#: Dask event topic of the ``start`` messages the driver counts running cells with.
EVENT_TOPIC = "polarinterp-study"

_LOCK = threading.Lock()
_EXECUTOR: Executor | None = None


def _where() -> tuple[str, Any]:
    try:
        from distributed import get_worker

        w = get_worker()
        return str(w.address), w
    except (ImportError, ValueError):
        return "local", None


def shutdown_executor() -> None:
    """Kill this process's executor child (at exit, and when a study closes)."""
    global _EXECUTOR
    if _EXECUTOR is not None:
        _EXECUTOR.close()
        _EXECUTOR = None


atexit.register(shutdown_executor)


def run_cell_task(job: dict[str, Any], timeout: float | None) -> dict[str, Any]:
    """Run one cell (a :class:`~polarinterp.study.cell.CellJob` as data) with its time limit.

    Raises
    ------
    ExecutorDiedError
        The executor died under the cell (the rows it sent are lost with the attempt).

    Returns
    -------
    dict
        ``rows`` (every run's row; a timeout appends a failure row),
        ``files`` (``keep_outputs``), ``worker``, ``executor`` (pid, starts, startup s).
    """
    global _EXECUTOR
    where, worker = _where()
    with _LOCK:
        if _EXECUTOR is None:
            _EXECUTOR = Executor(where)
        if worker is not None:
            worker.log_event(EVENT_TOPIC, {"event": "start", "cell": job["index"],
                                           "worker": where})
        out = _EXECUTOR.run(job, timeout)
    rows = out["rows"]
    if out["status"] == "died":  # like a dead worker: this attempt is lost, Dask retries
        raise out["error"]
    if out["status"] != "ok":
        last = rows[-1]["repeat"] if rows else None
        rows.append({
            "study": job["study"],
            "cell": job["index"],
            "fingerprint": job["fingerprint"],
            **job["values"],
            "worker": where,
            **process_columns(),
            **environment(),
            "repeat": 0 if last is None else last + 1,
            "timed": True,
            **failure_row(out["error"], "timeout" if out["status"] == "timeout" else "error"),
        })
    ex = out["executor"]
    for r in rows:  # how often this worker's executor started, and how long the last took
        r["executor_starts"] = ex["starts"]
        r["executor_startup_s"] = ex["startup_s"]
    return {"rows": rows, "files": out["files"], "worker": where, "executor": ex}
