"""The results of a study on disk: one file per finished cell, consolidated into tables.

Layout of the output directory ``DIR``:

* ``study.yaml`` — the study as run; ``cells.json`` — every cell: index, values,
  fingerprint and run config (``polarinterp run`` reproduces a cell from it);
* ``rows/<fingerprint>.json`` — the rows of one finished cell, written by the driver
  (temporary file, ``fsync``, rename) as soon as the cell finishes: a killed driver loses
  no finished cell, and a cell's rows are written once however often it ran (its
  fingerprint is the file name; a rerun replaces the file whole);
* ``results.parquet`` and ``results.csv`` — every row of the study's current cells,
  rewritten atomically on each flush (at most every :attr:`ResultStore.flush_every`
  seconds while running, and at the end);
* ``cells/<fingerprint>/`` — ``field.npz``, ``singularities.json``, ``report.json`` and
  ``config.yaml`` of each cell with ``keep_outputs``;
* ``.lock`` — held (``flock``) while a driver uses the directory: a second driver on it
  is refused.

A cell counts as done when its file holds ``repeats`` timed rows or a failure (failures
are run again with ``retry_failed``); rows of fingerprints that are not cells of the
current study stay in ``rows/`` but not in the tables.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from polarinterp.errors import InputError, OutputError
from polarinterp.io.atomic import atomic_output_dir, atomic_write_path, parent_problem
from polarinterp.io.files import read_json_file
from polarinterp.run.report import jsonable
from polarinterp.study.load import Cell, Study

__all__ = ["LEADING_COLUMNS", "ResultStore", "cell_complete", "finalize_rows"]

#: Columns first in the tables (after the study's axes, which follow ``fingerprint``).
LEADING_COLUMNS = ("study", "cell", "fingerprint")
_AFTER_AXES = (
    "seed", "repeat", "timed", "phase", "status", "cell_status", "error_type",
    "error_message", "mesh_source", "n_vertices", "n_faces", "genus", "n_boundary_loops",
    "N", "frames", "seconds.total", "seconds.pipeline", "seconds.glue",
)  # fmt: skip


def finalize_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Stamp ``cell_status`` (``ok``, or the first failure's status) on every row."""
    status = next((r["status"] for r in rows if r.get("status") != "ok"), "ok")
    if not rows:
        status = "error"
    return [{**r, "cell_status": status} for r in rows]


def cell_complete(rows: list[dict[str, Any]], repeats: int, retry_failed: bool) -> bool:
    """Whether stored rows finish a cell (``repeats`` timed ok rows, or a failure)."""
    if any(r.get("status") != "ok" for r in rows):
        return not retry_failed
    return sum(1 for r in rows if r.get("timed")) >= repeats


#: What a study writes into its directory (hidden ``.<entry>…`` names: its temporaries).
STUDY_ENTRIES = frozenset({"study.yaml", "cells.json", "rows", "results.parquet", "results.csv",
                           "summary.md", "plots", "cells", ".lock"})


def _rows_of(data: Any, fingerprint: str) -> list[dict[str, Any]] | None:
    """The rows a ``rows/<fingerprint>.json`` holds, or ``None`` when it is not a list of
    this cell's rows (hand-edited, another tool's): then the cell runs again."""
    rows = data.get("rows") if isinstance(data, dict) else None
    if not isinstance(rows, list) or not rows:
        return None
    for r in rows:
        if not (isinstance(r, dict) and isinstance(r.get("status"), str)
                and r.get("fingerprint") == fingerprint):  # fmt: skip
            return None
        if r["status"] == "ok" and not _complete_ok_row(r):
            return None
    return rows


#: What every successful run's row holds, and the type the summary reads it as.
_OK_COLUMNS: dict[str, tuple[type, ...]] = {
    "repeat": (int,), "timed": (bool,), "phase": (str,), "seconds.total": (int, float),
    "seconds.pipeline": (int, float), "n_faces": (int,), "n_vertices": (int,), "N": (int,),
}  # fmt: skip


def _complete_ok_row(row: dict[str, Any]) -> bool:
    """A successful run's row with its columns present, of their types, and finite: a
    row file that lost one (hand-edited) makes its cell run again instead of breaking
    the summary."""
    import math

    for key, types in _OK_COLUMNS.items():
        v = row.get(key)
        if not isinstance(v, types) or (isinstance(v, bool) and bool not in types):
            return False
        if isinstance(v, float) and not math.isfinite(v):
            return False
    return True


def _write_json(path: Path, data: Any) -> None:
    with atomic_write_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(jsonable(data), fh, indent=1, allow_nan=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())


class ResultStore:
    """Rows of a study's cells, on disk when ``directory`` is given (else in memory).

    Parameters
    ----------
    study : Study
    directory : Path or None
    """

    flush_every = 2.0

    def __init__(self, study: Study, directory: str | Path | None) -> None:
        self.study = study
        self.dir = Path(directory) if directory is not None else None
        self.rows: dict[str, list[dict[str, Any]]] = {}
        self._last_flush = 0.0
        self._dirty = False
        self._lock: Any = None

    # -- set-up --------------------------------------------------------------------------
    def load(self) -> None:
        """Load the rows of earlier runs of the current cells (nothing is created; an
        existing ``DIR`` is locked)."""
        if self.dir is None:
            return
        if self.dir.exists() and not self.dir.is_dir():
            raise InputError(f"{self.dir}: the results directory is a file")
        if not self.dir.is_dir():
            if not self.dir.parent.is_dir():  # the rule of every command's output (a typo)
                raise OutputError(f"{self.dir}: cannot write, {parent_problem(self.dir.parent)}")
            return
        self._check_is_study_dir()
        self._acquire()
        for c in self.study.cells:
            path = self.dir / "rows" / f"{c.fingerprint}.json"
            if path.is_file():
                try:
                    data = read_json_file(path, kind="config")
                except InputError:
                    continue  # unreadable, too large or too deep: the cell runs again
                rows = _rows_of(data, c.fingerprint)
                if rows is not None:  # else not rows of this cell: it runs again
                    self.rows[c.fingerprint] = rows

    def _note_another_study(self) -> None:
        """Warn when ``DIR`` held another study — none of its cells is one of this study's
        — whose rows stay in ``rows/`` but leave the tables (resuming the same study, edited
        or with more axis values, shares cells and says nothing)."""
        import warnings

        from polarinterp.errors import PolarInterpWarning

        assert self.dir is not None
        try:
            old = read_json_file(self.dir / "cells.json", kind="config")
            before = {c["fingerprint"] for c in old}
        except (InputError, TypeError, KeyError):
            return  # none, or unreadable: nothing to compare with
        now = {c.fingerprint for c in self.study.cells}
        if before and not before & now:
            warnings.warn(PolarInterpWarning(
                f"{self.dir}: it held another study ({len(before)} cells, none of this one's); "
                "their rows stay in rows/, out of the tables"), stacklevel=3)

    def _check_is_study_dir(self) -> None:
        """Refuse an existing directory holding anything a study does not write: the
        tables would be written over a user's files (``-o ~`` by mistake)."""
        assert self.dir is not None
        try:
            names = sorted(e.name for e in self.dir.iterdir())
        except OSError as exc:
            raise InputError(f"{self.dir}: cannot read the results directory "
                             f"({exc.strerror or exc})") from None  # fmt: skip
        foreign = [n for n in names if n not in STUDY_ENTRIES  # a dead driver's temporaries
                   and not any(n.startswith("." + e) for e in STUDY_ENTRIES)]
        if foreign:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more"
                                              if len(foreign) > 3 else "")  # fmt: skip
            raise InputError(
                f"{self.dir}: not a study's results directory (it holds {shown}); give a new or "
                "empty directory, or the one a study wrote"
            )

    def open(self, study_text: str | None) -> None:
        """Create ``DIR`` (and ``rows/``) and write ``study.yaml`` and ``cells.json``
        (:meth:`load` first to resume)."""
        if self.dir is None:
            return
        if self.dir.exists() and not self.dir.is_dir():
            raise InputError(f"{self.dir}: the results directory is a file")
        self.dir.mkdir(parents=True, exist_ok=True)
        if self._lock is None:
            self._acquire()
        (self.dir / "rows").mkdir(exist_ok=True)
        for junk in (self.dir / "rows").glob(".*.tmp.json"):  # a killed driver's half-write
            junk.unlink()
        if study_text is not None:
            self._note_another_study()
            with atomic_write_path(self.dir / "study.yaml") as tmp:
                tmp.write_text(study_text, encoding="utf-8")
        _write_json(self.dir / "cells.json", [
            {"cell": c.index, "values": c.values, "fingerprint": c.fingerprint,
             "config": c.config}
            for c in self.study.cells
        ])

    def _acquire(self) -> None:
        """Hold ``DIR/.lock`` (POSIX ``flock``; elsewhere the directory is not locked)."""
        assert self.dir is not None
        fh = open(self.dir / ".lock", "a+", encoding="ascii")
        if os.name == "posix":
            import fcntl

            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                raise InputError(
                    f"{self.dir}: another study is running in this directory"
                ) from None
        self._lock = fh

    def close(self) -> None:
        """Release the directory."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def done(self, cell: Cell, retry_failed: bool = False) -> bool:
        """Whether ``cell`` has its rows already."""
        rows = self.rows.get(cell.fingerprint)
        return rows is not None and cell_complete(rows, self.study.model.repeats, retry_failed)

    # -- results -------------------------------------------------------------------------
    def add(self, cell: Cell, rows: list[dict[str, Any]], files: dict[str, bytes]) -> None:
        """Record a finished cell (its file first, then the tables when a flush is due)."""
        rows = finalize_rows(rows)
        self.rows[cell.fingerprint] = rows
        if self.dir is not None:
            if files:
                (self.dir / "cells").mkdir(exist_ok=True)
                with atomic_output_dir(self.dir / "cells" / cell.fingerprint,
                                       overwrite=True) as tmp:
                    for name, data in files.items():
                        (tmp / name).write_bytes(data)
                    (tmp / "config.yaml").write_text(cell.yaml(), encoding="utf-8")
            _write_json(self.dir / "rows" / f"{cell.fingerprint}.json", {
                "fingerprint": cell.fingerprint, "cell": cell.index, "values": cell.values,
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "rows": rows,
            })
        self._dirty = True
        self.flush()

    def frame(self) -> Any:
        """Every row of the current cells as a :class:`pandas.DataFrame` (axes as columns)."""
        import pandas as pd

        records = []
        axes = [a.key for a in self.study.axes]
        for c in self.study.cells:
            for r in self.rows.get(c.fingerprint, []):
                records.append({**r, "study": self.study.name, "cell": c.index, **c.values})
        df = pd.DataFrame.from_records(records)
        order = list(dict.fromkeys((*LEADING_COLUMNS, *axes, *_AFTER_AXES)))
        if df.empty:
            return pd.DataFrame(columns=order)
        for col in ("error_type", "error_message", "error_detail"):  # documented columns,
            if col not in df:  # there when nothing failed too (None)
                df[col] = None
        lead = [c for c in order if c in df]
        df = df[lead + [c for c in df.columns if c not in lead]]
        return df.sort_values(["cell", "repeat"], kind="stable").reset_index(drop=True)

    def flush(self, force: bool = False) -> None:
        """Rewrite ``results.parquet`` / ``results.csv`` (atomically) if due or ``force``."""
        if self.dir is None or not (self._dirty or force):
            return
        now = time.monotonic()
        if not force and now - self._last_flush < self.flush_every:
            return
        df = self.frame()
        for col in df.columns:  # one type per column for parquet (e.g. a None/str column)
            if df[col].dtype == object:
                kinds = {type(v) for v in df[col] if v is not None and v == v}
                if len(kinds) > 1:
                    df[col] = df[col].map(lambda v: v if v is None or v != v else str(v))
        with atomic_write_path(self.dir / "results.parquet") as tmp:
            df.to_parquet(tmp, index=False)
        with atomic_write_path(self.dir / "results.csv") as tmp:
            df.to_csv(tmp, index=False)
        self._last_flush = now
        self._dirty = False
