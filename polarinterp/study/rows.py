"""The rows of a study's results table: one per run of a cell, from its ``report.json`` data.

A row (a flat mapping; ``docs/study.md`` lists the columns) holds the cell's varied keys
(by label) and fingerprint; which run it is (``repeat``, −1 for the warm-up; ``timed``;
``phase``: ``cold`` when the run built its mesh, ``warm`` when the mesh and its
preparations came from the worker's cache); seconds in total, per setup step, per stage
and in the runner's glue; the peak resident memory of the run; every stage's solver,
status and objective (summed or maximised over segments); the quality metrics of
``report.json`` and the linear baseline's; the process, the machine and package versions.
A failed run has ``status`` ``error`` or ``timeout`` with ``error_type`` and
``error_message``.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import socket
import sys
import traceback
from importlib import metadata
from typing import Any

from polarinterp.errors import PolarInterpError

__all__ = ["PACKAGES", "environment", "failure_row", "run_row"]

#: Distributions whose versions every row records (absent ones are left out).
PACKAGES = (
    "polarinterp", "numpy", "scipy", "libigl", "highspy", "cvxpy", "scs", "clarabel",
    "pyamg", "potpourri3d", "cholespy", "pymetis", "pydantic", "dask", "distributed",
)  # fmt: skip

#: Status keys summed over segments (the others are maximised, strings joined).
_SUMMED = (
    "objective", "relaxed_objective", "iterations", "paths", "path_vertices", "seconds",
    "sources", "targets",
)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@functools.lru_cache(maxsize=1)
def environment() -> dict[str, Any]:
    """Machine, process and package versions (the same for every row of a process)."""
    out: dict[str, Any] = {
        "host": socket.gethostname(),
        "machine": platform.machine(),
        "cpu_model": _cpu_model(),
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")
        or os.environ.get("OMP_NUM_THREADS")
        or "unpinned",
    }
    for dist in PACKAGES:
        try:
            out[f"version.{dist}"] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return out


def _merge(values: list[Any], key: str) -> Any:
    vals = [v for v in values if v is not None]
    if not vals:
        return None
    if all(isinstance(v, bool) for v in vals):
        return all(vals)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return sum(vals) if key in _SUMMED else max(vals)
    texts = list(dict.fromkeys(str(v) for v in vals))
    return "|".join(texts)


def _statuses(segments: list[dict[str, Any]]) -> dict[str, Any]:
    """``<stage>.<key>`` of every scalar status, merged over segments."""
    acc: dict[str, list[Any]] = {}
    for seg in segments:
        for kind, st in seg.items():
            if not isinstance(st, dict):
                continue
            for k, v in st.items():
                if isinstance(v, (bool, int, float, str)) or v is None:
                    acc.setdefault(f"{kind}.{k}", []).append(v)
                elif k == "legalization" and isinstance(v, dict):
                    acc.setdefault(f"{kind}.corrected_frames", []).append(
                        len(v.get("corrected_frames", []))
                    )
                    acc.setdefault(f"{kind}.failed_frames", []).append(
                        len(v.get("failed_frames", []))
                    )
    out = {k: _merge(v, k.rsplit(".", 1)[1]) for k, v in acc.items()}
    for k in [k for k in out if k.endswith(("corrected_frames", "failed_frames"))]:
        out[k] = int(sum(acc[k]))
    return out


def _third_party(report: dict[str, Any]) -> str:
    """``"polarinterp-probe 0.1.0"``: the third-party distributions (or plugin names) the
    run used, with their versions, comma-separated ("" when only built-ins)."""
    out = []
    for p in (report.get("plugins") or {}).get("providers", []):
        if not p.get("builtin"):
            who = p.get("distribution") or p.get("plugin") or "?"
            out.append(f"{who} {p['version']}" if p.get("version") else who)
    return ", ".join(sorted(set(out)))


def run_row(report: dict[str, Any]) -> dict[str, Any]:
    """The columns a successful run contributes, from :func:`polarinterp.run.build_report`.

    Parameters
    ----------
    report : dict
        ``report.json``'s data.

    Returns
    -------
    dict
    """
    mesh = report["mesh"]
    timings = report["timings"]
    setup = {k: float(v) for k, v in timings["setup"].items()}
    stages = {k: float(v["seconds"]) for k, v in timings["stages"].items()}
    total = float(timings["total"])
    pipeline = total - sum(setup.values())
    row: dict[str, Any] = {
        "status": "ok",
        "run_id": report["run_id"],
        "fingerprint_run": report["fingerprint"],
        "pipeline": report["pipeline"],
        "plugins": _third_party(report),
        "mesh_source": mesh["source"],
        "n_vertices": mesh["n_vertices"],
        "n_faces": mesh["n_faces"],
        "n_edges": mesh["n_edges"],
        "genus": mesh["genus"],
        "n_boundary_loops": mesh["n_boundary_loops"],
        "N": report["N"],
        "frames": report["frames"],
        "seconds.total": total,
        "seconds.pipeline": pipeline,
        "seconds.glue": pipeline - sum(stages.values()),
    }
    row.update({f"seconds.setup.{k}": v for k, v in setup.items()})
    row.update({f"seconds.{k}": v for k, v in stages.items()})
    for part in ("runner", "output"):  # the runner's own steps, the files (report.json)
        row.update({f"seconds.{part}.{k}": float(v) for k, v in timings.get(part, {}).items()})
    if "unaccounted" in timings:
        row["seconds.unaccounted"] = float(timings["unaccounted"])
    peak = (report.get("memory") or {}).get("peak_rss_bytes")
    if peak is not None:
        row["memory.peak_rss_bytes"] = int(peak)
    for kind, s in report["plugins"]["stages"].items():
        b = s.get("backend")
        row[f"choice.{kind}"] = s["name"] + (f" ({b['name']})" if b else "")
    for kind, b in report["plugins"]["backends"].items():
        row[f"backend.{kind}"] = b["name"]
    row.update(_statuses(report["statuses"]))
    metrics = report["metrics"]
    for k, v in metrics.items():
        if isinstance(v, (bool, int, float, str)) or v is None:
            row[k] = v
    mism = metrics.get("mismatched_frames") or []
    row["n_mismatched_frames"] = len(mism)
    row["mismatched_frames"] = json.dumps(mism)
    comp = report.get("comparison") or {}
    for k in ("mean_angle_change", "max_angle_change"):
        lin = (comp.get(k) or {}).get("linear")
        if lin is not None:
            row[f"linear.{k}"] = lin
    if "topology_changes" in comp:
        row["linear.topology_changes"] = len(comp["topology_changes"]["linear"])
    if "zero_faces" in comp:
        row["linear.zero_faces"] = comp["zero_faces"]["linear"]
    base = report.get("baseline")
    if base:
        row["linear.index_theorem"] = all(b.get("index_theorem", True) for b in base)
    return row


#: What a plugin's error says to see its traceback on the command line, and what it
#: says in a study's results instead.
_TRACEBACK_HINT = ("POLARINTERP_TRACEBACK=1 shows where", "error_detail shows where")


def failure_row(err: BaseException, status: str = "error") -> dict[str, Any]:
    """The columns of a failed run: ``status``, ``error_type``, ``error_message``
    and, for errors that are not polarinterp's own — or polarinterp's naming a plugin's
    exception (its ``__cause__``) —, the last frames of that traceback in
    ``error_detail``."""
    msg = str(err).strip() or type(err).__name__
    row: dict[str, Any] = {
        "status": status,
        "error_type": type(err).__name__,
        "error_message": msg.replace(*_TRACEBACK_HINT)[:2000],
    }
    shown: BaseException | None = err
    if isinstance(err, PolarInterpError):
        cause = err.__cause__
        shown = cause if cause is not None and not isinstance(cause, PolarInterpError) else None
    if shown is not None and shown.__traceback__ is not None:
        tb = traceback.format_exception(type(shown), shown, shown.__traceback__)
        row["error_detail"] = "".join(tb[-3:])[-2000:]
    return row


def process_columns() -> dict[str, Any]:
    """``pid`` and the executable of this process."""
    return {"pid": os.getpid(), "executable": sys.executable}
