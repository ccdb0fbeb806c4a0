"""Solver comparison studies: many run configs, run on Dask, one results table.

A study file (``docs/study.md``) is a base run config and axes of dotted config keys;
its cells are their product. Every cell is resolved before anything runs, runs in a
Dask worker's executor process on meshes prepared once per worker, and adds its rows to
``results.parquet`` as it finishes.

==============  =====================================================================
module          what it holds
==============  =====================================================================
``model``       the study-file schema (:class:`StudyModel`)
``keys``        dotted run-config keys: checked against the schema, set in a mapping
``expand``      the cells: product of the axes, ``zip``, ``exclude``
``load``        :func:`load_study` / :func:`parse_study`: validate, expand, resolve
``cell``        one cell's runs (warm-up, repeats) and its rows
``rows``        the columns of a row, from ``report.json`` data
``cache``       the per-process mesh cache (content + Poisson backend)
``executor``    the child process a worker runs cells in (time limits, pinned BLAS)
``worker``      the Dask task
``execute``     the driver: Dask client or in-process, locality, collection
``store``       the results directory (per-cell files, parquet / csv)
``summary``     ``summary.md``; ``plots``: the PNGs
``api``         :func:`run_study`
==============  =====================================================================

Importing this package loads neither Dask nor pandas (``polarinterp validate`` uses it).
"""

from __future__ import annotations

from typing import Any

from polarinterp.study.load import Cell, Study, is_study_file, load_study, parse_study
from polarinterp.study.model import AxisValues, StudyModel

__all__ = [
    "AxisValues",
    "Cell",
    "Study",
    "StudyModel",
    "is_study_file",
    "load_study",
    "parse_study",
    "run_study",
]


def run_study(path_or_model: Any, client: Any = None, **kwargs: Any) -> Any:
    """Run a study; see :func:`polarinterp.study.api.run_study`."""
    from polarinterp.study.api import run_study as _run

    return _run(path_or_model, client, **kwargs)
