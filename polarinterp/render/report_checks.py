"""A run's ``report.json`` as ``render`` reads it: agreeing with ``field.npz`` (mesh
size, ``N``, frames), and, for the plots, every entry they draw of its type, finite and of
the run's length — checked before anything is drawn, so a damaged report is one line
naming the key, not a traceback from matplotlib or numpy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from polarinterp.errors import InputError
from polarinterp.io.files import read_json_file
from polarinterp.limits import is_finite_number, shown

__all__ = ["MAX_TIMING_ENTRIES", "check_plot_fields", "check_report"]


#: Entries a report's ``timings`` group may hold for the plots (a run's have ~10).
MAX_TIMING_ENTRIES = 256


def check_plot_fields(path: Path, rep: dict[str, Any], n_frames: int, nV: int) -> None:
    """The ``report.json`` entries the plots read: absent, or of their type, finite and
    of the run's length (a damaged one gave tracebacks from matplotlib and numpy).

    Raises
    ------
    InputError
        Naming the key and what it holds.
    """
    def numbers(key: str, v: object, n: int | None, top: int | None = None) -> None:
        if v is None:
            return
        if not isinstance(v, list):
            raise InputError(f"{path}: {key} must be a list, not {type(v).__name__}")
        bad = next((x for x in v if not is_finite_number(x) or (top is not None and not (
            isinstance(x, int) and 0 <= x <= top))), "-")  # fmt: skip
        if bad != "-":
            what = f"integers from 0 to {top}" if top is not None else "finite numbers"
            raise InputError(f"{path}: {key} holds {shown(bad)}; expected {what}")
        if n is not None and len(v) != n:
            raise InputError(f"{path}: {key} has {len(v)} entries for the run's {n}")

    t = rep.get("timings")
    if t is not None:
        if not isinstance(t, dict):
            raise InputError(f"{path}: timings must be an object")
        for group in ("stages", "setup", "startup", "runner", "output"):
            g = t.get(group)
            if g is None:
                continue
            if not isinstance(g, dict) or len(g) > MAX_TIMING_ENTRIES:
                raise InputError(f"{path}: timings.{group} must be an object of at most "
                                 f"{MAX_TIMING_ENTRIES} entries")  # fmt: skip
            for k, v in g.items():
                sec = v.get("seconds") if group == "stages" and isinstance(v, dict) else v
                if not is_finite_number(sec) or len(str(k)) > 200:
                    raise InputError(f"{path}: timings.{group}.{shown(k)} must hold seconds "
                                     "(a finite number) under a short name")  # fmt: skip
        for key in ("total", "unaccounted"):
            if t.get(key) is not None and not is_finite_number(t[key]):
                raise InputError(f"{path}: timings.{key} must be a finite number")
    m = rep.get("metrics")
    if m is not None and not isinstance(m, dict):
        raise InputError(f"{path}: metrics must be an object")
    for key in ("per_step_mean", "per_step_max"):
        numbers(f"metrics.{key}", (m or {}).get(key), n_frames - 1)
    base = rep.get("baseline")
    if base is None:
        return
    if not isinstance(base, list):
        raise InputError(f"{path}: baseline must be a list of segments or null")
    for j, seg in enumerate(base):
        where = f"baseline[{j}]"
        if not isinstance(seg, dict):
            raise InputError(f"{path}: {where} must be an object")
        for key in ("per_step_mean", "per_step_max"):
            numbers(f"{where}.{key}", seg.get(key), None)
        numbers(f"{where}.n_singularities", seg.get("n_singularities"), None, nV)
        numbers(f"{where}.topology_changes", seg.get("topology_changes"), None, n_frames)
        if "first_frame" in seg and not (isinstance(seg["first_frame"], int)
                                         and not isinstance(seg["first_frame"], bool)
                                         and 0 <= seg["first_frame"] < n_frames):  # fmt: skip
            raise InputError(f"{path}: {where}.first_frame must be a frame number")


def check_report(path: Path, N: int, n_frames: int, nV: int | None = None,
                  nF: int | None = None) -> dict[str, Any]:  # fmt: skip
    rep = read_json_file(path)
    if not isinstance(rep, dict):
        raise InputError(f"{path}: expected a JSON object")
    mesh = rep.get("mesh") if isinstance(rep.get("mesh"), dict) else {}
    for key, have in (("n_vertices", nV), ("n_faces", nF)):
        if have is not None and key in mesh and mesh[key] != have:
            raise InputError(f"{path}: its mesh has {key} = {mesh[key]} but field.npz's has "
                             f"{have} (the report of another run?)")  # fmt: skip
    if "N" in rep and rep["N"] != N:
        raise InputError(f"{path}: N = {rep['N']} but field.npz has N = {N} (N mismatch)")
    if "frames" in rep and rep["frames"] != n_frames - 1:
        raise InputError(
            f"{path}: frames = {rep['frames']} but field.npz has {n_frames - 1} (n + 1 frames)"
        )
    return rep
