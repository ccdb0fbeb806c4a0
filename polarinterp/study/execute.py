"""Running a study's cells: on Dask (a local cluster or any scheduler) or in-process.

:func:`execute` takes the cells that are not done yet and

* ``sync``: runs them one after another in this process (for debugging: no executor
  child, so ``timeout_s`` is not enforced and BLAS threads are whatever this process
  has);
* otherwise submits one task per cell (:func:`polarinterp.study.worker.run_cell_task`)
  to a :class:`distributed.Client` — the one given, one connected to ``scheduler``, or a
  :class:`distributed.LocalCluster` of ``workers`` processes with one thread each —
  and collects them with :func:`distributed.as_completed`, storing each cell's rows as
  it finishes.

Locality: the cells are grouped by mesh and Poisson backend, and the groups are dealt to
the workers (largest first, to the least loaded; a group larger than a fair share is
split) as *loose* restrictions (``workers=[address]``, ``allow_other_workers=True``), so a
worker prepares each of its meshes once, and a cell whose worker died runs elsewhere.
Dask reschedules a task whose worker died; after ``distributed.scheduler.allowed-failures``
deaths the cell is recorded as ``KilledWorker``. A task whose executor process died is run
again up to :data:`EXECUTOR_RETRIES` times, then recorded as ``ExecutorDiedError``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import signal
import threading
import time
import uuid
import warnings
from collections import OrderedDict
from collections.abc import Iterator
from typing import Any

from polarinterp.errors import InputError
from polarinterp.study.load import Cell, Study
from polarinterp.study.progress import StudyProgress
from polarinterp.study.rows import environment, failure_row
from polarinterp.study.store import ResultStore

__all__ = [
    "EXECUTOR_RETRIES",
    "assign_workers",
    "close_client",
    "default_workers",
    "execute",
    "open_client",
]

#: Attempts after the first when a cell's executor process dies under it.
EXECUTOR_RETRIES = 2


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return max(os.cpu_count() or 1, 1)


def assign_workers(cells: list[Cell], workers: list[str]) -> dict[int, str]:
    """Cell index → preferred worker: mesh groups dealt largest first to the least loaded
    worker, groups above a fair share split."""
    if not workers:
        return {}
    groups: OrderedDict[str, list[Cell]] = OrderedDict()
    for c in cells:
        groups.setdefault(c.group, []).append(c)
    share = max(math.ceil(len(cells) / len(workers)), 1)
    chunks = [g[i : i + share] for g in groups.values() for i in range(0, len(g), share)]
    chunks.sort(key=len, reverse=True)
    load = dict.fromkeys(workers, 0)
    out: dict[int, str] = {}
    for chunk in chunks:
        w = min(workers, key=lambda a: load[a])
        load[w] += len(chunk)
        for c in chunk:
            out[c.index] = w
    return out


#: A scheduler address: ``tcp://HOST:PORT`` (also ``tls://``, ``inproc://``, ``ucx://``), or
#: ``HOST:PORT``.
SCHEDULER_ADDRESS = re.compile(r"(?:(?:tcp|tls|ucx|inproc)://)?(?:\[[0-9a-fA-F:.]+\]|[^\s:/\[\]]+)"
                               r":[0-9]{1,5}/?")


#: Seconds a scheduler has to complete the handshake (Client's own timeout does not cover a
#: server that accepts the connection and never answers, e.g. an HTTP server).
CONNECT_TIMEOUT = 45.0


def _connect(Client: Any, scheduler: str) -> Any:
    """``Client(scheduler)``, or one :class:`InputError` when it fails or does not answer
    within :data:`CONNECT_TIMEOUT` (connected on a daemon thread, so a hung handshake is
    left behind rather than waited for)."""
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = Client(scheduler, timeout=30)
        except BaseException as err:  # handed to the caller's thread
            box["error"] = err

    t = threading.Thread(target=connect, name="polarinterp-dask-connect", daemon=True)
    t.start()
    t.join(CONNECT_TIMEOUT)
    hint = "the dashboard's port? 'dask scheduler' prints the scheduler's address"
    if t.is_alive():
        raise InputError(f"{scheduler} did not answer as a Dask scheduler within "
                         f"{CONNECT_TIMEOUT:g} s ({hint})")  # fmt: skip
    err = box.get("error")
    if isinstance(err, OSError):
        raise InputError(f"cannot connect to the Dask scheduler {scheduler}: {err}") from None
    if isinstance(err, (MemoryError, ValueError, TypeError)):  # garbage from another server
        raise InputError(f"{scheduler} does not answer as a Dask scheduler "
                         f"({type(err).__name__}; {hint})") from None
    if err is not None:
        raise err
    return box["client"]


def open_client(scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """``(client, cluster)``: connected to ``scheduler``, else a new local cluster
    (``cluster`` is ``None`` when connecting to a scheduler)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - the study extra is missing
        raise InputError(
            "running a study needs dask.distributed: pip install 'polarinterp[study]' "
            "(or use --sync)"
        ) from None
    from polarinterp.threads import PINNED_THREADS

    if scheduler is not None:
        m = SCHEDULER_ADDRESS.fullmatch(scheduler)
        port = int(scheduler.rstrip("/").rsplit(":", 1)[1]) if m else 0
        if not m or not 1 <= port <= 65535:
            why = "" if not m else f" (port {port} is not in 1 … 65535)"
            raise InputError(f"--scheduler {scheduler!r} is not a scheduler address{why} (give "
                             "tcp://HOST:PORT, as 'dask scheduler' prints it)")  # fmt: skip
        client = _connect(Client, scheduler)
        try:
            client.wait_for_workers(1, timeout=120)
        except TimeoutError:
            client.close()
            raise InputError(f"no worker joined the Dask scheduler {scheduler} within "
                             "120 s") from None
        return client, None
    n = workers or default_workers()
    cores = os.cpu_count() or 1
    if n > 4 * cores:  # each is a process running one cell at a time, one BLAS thread
        raise InputError(f"{n} workers on {cores} cores: a local cluster takes at most "
                         f"{4 * cores} (4 per core; more only wait for each other)")  # fmt: skip
    with warnings.catch_warnings(), _sigint_ignored():  # (the scheduler's HTTP server
        # moving off a busy 8787) the worker processes start with SIGINT ignored, which
        # they keep: a terminal's Ctrl-C reaches the whole process group, and each worker
        # printed its traceback; the driver alone handles it and closes the cluster
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
            env=dict(PINNED_THREADS),
        )
    return Client(cluster), cluster


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while processes are started (they inherit it: Python installs its
    KeyboardInterrupt handler only where SIGINT is not ignored at start-up); the main
    thread only (elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


def _failure(study: Study, cell: Cell, err: BaseException, where: str) -> dict[str, Any]:
    return {
        "study": study.name, "cell": cell.index, "fingerprint": cell.fingerprint,
        **cell.values, "worker": where, **environment(), "repeat": 0, "timed": True,
        **failure_row(err),
    }


def _job(study: Study, cell: Cell) -> dict[str, Any]:
    from polarinterp.study.cell import CellJob

    m = study.model
    return CellJob(
        study=study.name, index=cell.index, fingerprint=cell.fingerprint,
        config=cell.config, values=cell.values, group=cell.group, repeats=m.repeats,
        warmup=m.warmup, cache_meshes=m.cache_meshes, keep_outputs=m.keep_outputs,
    ).as_dict()


def _status(rows: list[dict[str, Any]]) -> tuple[str, str | None]:
    bad = next((r for r in rows if r.get("status") != "ok"), None)
    if bad is None:
        return "ok", None
    return str(bad["status"]), f"{bad.get('error_type')}: {bad.get('error_message')}"


def execute(
    study: Study,
    store: ResultStore,
    cells: list[Cell],
    *,
    client: Any = None,
    sync: bool = False,
    progress: StudyProgress | None = None,
) -> dict[str, Any]:
    """Run ``cells`` on ``client`` (or in this process with ``sync``) and store their rows.

    Returns
    -------
    dict
        ``workers``, ``wall_s`` (from the first submission) and ``ran``.
    """
    progress = progress or StudyProgress()
    stats: dict[str, Any] = {"workers": 1, "wall_s": 0.0, "ran": len(cells)}
    if not cells:
        return stats
    if sync:
        from polarinterp.study.cell import CellJob, CellRunner

        if study.model.timeout_s is not None:
            progress.message("note: --sync does not enforce timeout_s")
        runner = CellRunner(study.model.cache_meshes, where="sync")
        progress.start(len(cells), 1, len(study.cells) - len(cells))
        t0 = time.perf_counter()
        try:
            for c in cells:
                rows: list[dict[str, Any]] = []
                files: dict[str, bytes] = {}

                def emit(kind: str, payload: Any, rows=rows, files=files) -> None:
                    (rows.append if kind == "row" else files.update)(payload)

                progress.running(1)
                runner.run(CellJob(**_job(study, c)), emit)
                store.add(c, rows, files)
                progress.finished(c, *_status(rows))
        finally:
            stats["wall_s"] = time.perf_counter() - t0
            progress.stop()
        return stats
    if client is None:
        raise ValueError("execute needs a Dask client (or sync=True)")
    return _run_dask(study, store, cells, client, progress, stats)


def close_client(client: Any, cluster: Any = None) -> None:
    """Shut the workers' executors down (freeing their caches), close the client and the
    cluster (those :func:`open_client` opened)."""
    from polarinterp.study.worker import shutdown_executor

    with contextlib.suppress(Exception):  # workers that are already gone
        client.run(shutdown_executor)
    with contextlib.suppress(Exception):  # closing a cluster that is going away
        client.close()
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close()


def _run_dask(
    study: Study,
    store: ResultStore,
    cells: list[Cell],
    client: Any,
    progress: StudyProgress,
    stats: dict[str, Any],
) -> dict[str, Any]:
    from distributed import as_completed

    from polarinterp.study.worker import EVENT_TOPIC, run_cell_task

    addresses = sorted(client.scheduler_info(n_workers=-1)["workers"])
    stats["workers"] = len(addresses)
    prefer = assign_workers(cells, addresses)
    order = sorted(cells, key=lambda c: (prefer.get(c.index, ""), c.group, c.index))
    nonce = uuid.uuid4().hex[:8]
    lock = threading.Lock()
    started: set[int] = set()
    finished: set[int] = set()

    def on_event(event: Any) -> None:
        msg = event[1] if isinstance(event, tuple) else event
        if isinstance(msg, dict) and msg.get("event") == "start":
            with lock:
                started.add(int(msg["cell"]))
                n = len(started - finished)
            progress.running(n)

    with contextlib.suppress(Exception):  # progress only: a scheduler without events
        client.subscribe_topic(EVENT_TOPIC, on_event)
    progress.start(len(cells), len(addresses), len(study.cells) - len(cells))
    t0 = time.perf_counter()
    futures = {}
    timeout = study.model.timeout_s
    for pos, c in enumerate(order):
        fut = client.submit(
            run_cell_task, _job(study, c), timeout,
            key=f"polarinterp-cell-{c.index}-{c.fingerprint[:12]}-{nonce}",
            workers=[prefer[c.index]] if c.index in prefer else None,
            allow_other_workers=True, pure=False, priority=-pos, retries=EXECUTOR_RETRIES,
        )
        futures[fut] = c
    try:
        for fut in as_completed(list(futures)):
            c = futures[fut]
            try:
                out = fut.result()
                rows, files = out["rows"], out["files"]
            except Exception as err:  # a dead worker (KilledWorker), a cancelled task …
                rows, files = [_failure(study, c, err, "?")], {}
            store.add(c, rows, files)
            with lock:
                finished.add(c.index)
                n = len(started - finished)
            progress.running(n)
            progress.finished(c, *_status(rows))
            fut.release()
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        stats["wall_s"] = time.perf_counter() - t0
        progress.stop()
        with contextlib.suppress(Exception):
            client.unsubscribe_topic(EVENT_TOPIC)
    return stats
