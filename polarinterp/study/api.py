"""``run_study``: a study file (or model) → its results table, on Dask or in-process."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from polarinterp.errors import InputError
from polarinterp.study.load import Study, load_study, parse_study
from polarinterp.study.model import StudyModel
from polarinterp.study.progress import StudyProgress
from polarinterp.study.store import ResultStore

__all__ = ["run_study"]


def _study(path_or_model: Any, pm: Any) -> tuple[Study, str | None]:
    if isinstance(path_or_model, Study):
        return path_or_model, path_or_model.text
    if isinstance(path_or_model, (str, Path)):
        study = load_study(path_or_model, pm)
        return study, study.text
    if isinstance(path_or_model, StudyModel):
        from polarinterp.config.yaml_io import dump_yaml

        study = parse_study(path_or_model, pm=pm)
        text = dump_yaml(path_or_model.model_dump(mode="json"))
        return study, text
    return parse_study(path_or_model, pm=pm), None


def _require(modules: list[str]) -> None:
    """The study extra's modules, or one :class:`InputError` naming what to install."""
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise InputError(
            f"running a study needs {', '.join(missing)}: pip install 'polarinterp[study]'"
        )


def run_study(
    path_or_model: Any,
    client: Any = None,
    *,
    output: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    sync: bool = False,
    rerun: bool = False,
    retry_failed: bool = False,
    progress: StudyProgress | None = None,
    pm: Any = None,
) -> Any:
    """Run a study and return its results table.

    Parameters
    ----------
    path_or_model : str, Path, StudyModel, Study or mapping
        A study file, or a study in memory (relative paths then relative to the working
        directory).
    client : distributed.Client, optional
        Run on this client's cluster (it is left running). Default: a
        :class:`distributed.LocalCluster` of ``workers`` processes, or ``scheduler``.
    output : str or Path, optional
        The results directory (``docs/study.md``): cells whose fingerprint has its rows
        there already are skipped. Default: nothing written, every cell runs.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``).
    workers : int, optional
        Worker processes of the local cluster (default: the cores).
    sync : bool
        Run in this process, one cell after another (no Dask; ``timeout_s`` is not
        enforced).
    rerun : bool
        Run every cell again.
    retry_failed : bool
        Run failed cells again.
    progress : StudyProgress, optional
    pm : PolarInterpPluginManager, optional

    Returns
    -------
    pandas.DataFrame
        One row per run of a cell (``docs/study.md``); ``df.attrs["study"]`` holds the
        run's statistics (cells run, skipped, failed, cache hits, wall time, workers).

    Raises
    ------
    ConfigValidationError
        The study or a cell does not validate (nothing is written then).
    InputError
        The ``study`` extra is not installed; the scheduler cannot be reached.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):  # fmt: skip
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    if sync and (scheduler is not None or client is not None or workers is not None):
        raise InputError("sync=True runs every cell in this process: give no scheduler, "
                         "client or workers with it")  # fmt: skip
    if scheduler is not None and client is not None:
        raise InputError("give a scheduler address or a client, not both")
    _require(["pandas", "pyarrow"] + ([] if sync or client is not None else ["distributed"])
             + (["matplotlib"] if output is not None else []))
    study, text = _study(path_or_model, pm)
    progress = progress or StudyProgress()
    from polarinterp.study.execute import close_client, execute, open_client

    store = ResultStore(study, output)
    cluster = None
    own = False
    try:
        store.load()
        todo = [c for c in study.cells if rerun or not store.done(c, retry_failed)]
        t0 = time.perf_counter()
        own = bool(todo) and not sync and client is None
        if own:  # before anything is written: a scheduler that is not there writes nothing
            progress.message("starting the Dask cluster" if scheduler is None
                             else f"connecting to {scheduler}")
            client, cluster = open_client(scheduler, workers)
        cluster_s = time.perf_counter() - t0
        store.open(text)
        try:
            stats = execute(study, store, todo, client=client, sync=sync, progress=progress)
        finally:
            store.flush(force=True)
            if own:
                close_client(client, cluster)
                own = False
        stats["cluster_s"] = cluster_s
        stats["total_s"] = time.perf_counter() - t0
        df = store.frame()
        if output is not None and not df.empty:
            from polarinterp.study.summary import write_summary

            write_summary(study, df, Path(output))
        stats.update(_counts(study, store, df, todo))
    finally:
        if own and client is not None:
            close_client(client, cluster)
        store.close()
    df.attrs["study"] = stats
    return df


def _counts(study: Study, store: ResultStore, df: Any, todo: list[Any]) -> dict[str, Any]:
    ran = {c.fingerprint for c in todo}
    status: dict[str, int] = {}
    for c in study.cells:
        rows = store.rows.get(c.fingerprint, [])
        s = rows[0].get("cell_status", "error") if rows else "missing"
        status[s] = status.get(s, 0) + 1
    mine = df[df["fingerprint"].isin(ran)] if not df.empty else df
    cache = mine["mesh_cache"].value_counts().to_dict() if "mesh_cache" in mine else {}
    return {
        "name": study.name,
        "cells": len(study.cells),
        "skipped_done": len(study.cells) - len(todo),
        "skipped_missing": len(study.skipped),
        "status": status,
        "cache": {str(k): int(v) for k, v in cache.items()},
    }
