"""What a picture is made of: a run's output directory, or one mesh and one field.

:func:`load_run` reads and checks the files of ``polarinterp run`` (``field.npz``,
``singularities.json``, optionally ``report.json`` and ``baseline.npz``) and
:func:`load_single` one mesh and one field file. Both return a :class:`RenderInput`:
the mesh, the polar frames (a :class:`FrameSeries`), the baseline's frames when asked.
Every inconsistency (a missing file or key, a shape that does not match the mesh, two
files that disagree on ``N`` or on the times) is an :class:`~polarinterp.errors.InputError`
naming the file and the key, raised before anything is drawn or written.

Singularities: a run's frames carry the **prescribed** indices of
``singularities.json`` (the fields have exactly these, ``report.json``'s
``metrics.singularities_match``); the baseline's frames and a single field have none
prescribed, so theirs are recomputed by principal matching
(:func:`polarinterp.field.field_indices`), once per frame, when first needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.io.files import read_json_file
from polarinterp.limits import MAX_INDEX, is_finite_number, shown
from polarinterp.mesh import TriMesh
from polarinterp.render.report_checks import check_plot_fields, check_report

__all__ = [
    "BASELINE_HINT",
    "FrameSeries",
    "RenderInput",
    "load_run",
    "load_single",
    "read_frames_npz",
]

FRAME_KEYS = ("V", "F", "N", "times", "vectors", "magnitudes")
#: How to get ``baseline.npz`` (said when ``--baseline`` does not find it).
BASELINE_HINT = (
    "re-run with 'output: {baseline_frames: true}' in the config "
    "(or polarinterp run … --baseline-frames)"
)


@dataclass
class FrameSeries:
    """A sequence of face fields on one mesh, and their singularities.

    Attributes
    ----------
    label : str
        ``"polar"``, ``"linear baseline"`` or the field file's name (with ``", frame K of
        N"`` for the last frame of a run's ``field.npz``).
    N : int
    times : (n+1,) float or None
        ``None`` for a single field.
    vectors : (n+1, |F|, 3) float
        A unit representative tangent vector per face and frame.
    magnitudes : (n+1, |F|) float
        Faces with magnitude 0 get no glyph.
    prescribed : list of dict or None
        Per frame ``{vertex: I}`` (non-zero integer numerators) and
    prescribed_loops : (n+1, |B|) int or None
        per loop, when known (a run's prescription); else recomputed on demand.
    """

    label: str
    N: int
    times: np.ndarray | None
    vectors: np.ndarray
    magnitudes: np.ndarray
    prescribed: list[dict[int, int]] | None = None
    prescribed_loops: np.ndarray | None = None
    _cache: dict[int, tuple[dict[int, int], np.ndarray]] = field(default_factory=dict, repr=False)

    @property
    def n_frames(self) -> int:
        """Number of frames (``n + 1``)."""
        return int(self.vectors.shape[0])

    def singularities(self, mesh: TriMesh, k: int) -> tuple[dict[int, int], np.ndarray]:
        """Frame ``k``'s singular vertices ``{vertex: I}`` and loop indices ``(|B|,)``."""
        if self.prescribed is not None and self.prescribed_loops is not None:
            return self.prescribed[k], self.prescribed_loops[k]
        if k not in self._cache:
            from polarinterp.field import NRoSyField, field_indices

            f = NRoSyField.from_vectors(mesh, self.N, self.vectors[k], source=self.label)
            _, idx = field_indices(mesh, f)
            sings = {int(v): int(idx.vertex[v]) for v in idx.singular_vertices}
            self._cache[k] = (sings, np.asarray(idx.boundary, dtype=np.int64))
        return self._cache[k]


@dataclass
class RenderInput:
    """A mesh and the frames to draw on it.

    Attributes
    ----------
    mesh : TriMesh
    polar : FrameSeries
    baseline : FrameSeries or None
    report : dict or None
        ``report.json``, when read.
    directory : Path or None
        The run's output directory (``None`` for a single field).
    frame_note : str or None
        For one frame of a run's ``field.npz`` read as a single field: ``"frame K of N"``.
    """

    mesh: TriMesh
    polar: FrameSeries
    baseline: FrameSeries | None = None
    report: dict[str, Any] | None = None
    directory: Path | None = None
    frame_note: str | None = None


def read_frames_npz(path: Path) -> dict[str, np.ndarray]:
    """Read and check a ``field.npz`` / ``baseline.npz`` of ``polarinterp run``.

    Returns
    -------
    dict
        ``V`` (|V|,3) float64, ``F`` (|F|,3) int64, ``N`` int, ``times`` (n+1,),
        ``vectors`` (n+1,|F|,3), ``magnitudes`` (n+1,|F|).
    """
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    from polarinterp.io.field_npz import read_npz_arrays

    a = read_npz_arrays(path)
    for key in FRAME_KEYS:
        if key not in a:
            raise InputError(f"{path}: key {key!r} is missing")
    V, F = np.asarray(a["V"]), np.asarray(a["F"])
    if V.ndim != 2 or V.shape[1] != 3 or V.dtype.kind not in "iuf" or not np.isfinite(V).all():
        raise InputError(f"{path}: key 'V' must be a finite (|V|, 3) array, got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu":
        raise InputError(f"{path}: key 'F' must be an integer (|F|, 3) array, got {F.shape}")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise InputError(f"{path}: key 'F' has a vertex index out of range")
    n_arr = np.asarray(a["N"])
    if n_arr.shape != () or n_arr.dtype.kind not in "iu" or not 1 <= int(n_arr) <= 64:
        raise InputError(f"{path}: key 'N' must be one integer in [1, 64]")
    times = np.asarray(a["times"], dtype=float)
    if times.ndim != 1 or len(times) < 1 or not np.isfinite(times).all():
        raise InputError(f"{path}: key 'times' must be a finite (n+1,) array")
    if (np.diff(times) <= 0).any():
        k = int(np.argmax(np.diff(times) <= 0))
        raise InputError(
            f"{path}: key 'times' must increase, but frame {k + 1} is at {times[k + 1]:g} "
            f"after {times[k]:g}"
        )
    nf, nF = len(times), len(F)
    vec, mag = np.asarray(a["vectors"]), np.asarray(a["magnitudes"])
    if vec.shape != (nf, nF, 3):
        raise InputError(
            f"{path}: key 'vectors' has shape {vec.shape}, expected ({nf}, {nF}, 3) "
            "(frames × faces × 3)"
        )
    if mag.shape != (nf, nF):
        raise InputError(f"{path}: key 'magnitudes' has shape {mag.shape}, expected ({nf}, {nF})")
    for key, arr in (("vectors", vec), ("magnitudes", mag)):
        if arr.dtype.kind != "f":
            raise InputError(f"{path}: key {key!r} has dtype {arr.dtype}, expected real "
                             "floating point (float64 or float32)")  # fmt: skip
    if not (np.isfinite(vec).all() and np.isfinite(mag).all()):
        raise InputError(f"{path}: keys 'vectors'/'magnitudes' hold non-finite values")
    if (mag < 0).any():
        k, f = np.unravel_index(int(np.argmax(mag < 0)), mag.shape)
        raise InputError(f"{path}: key 'magnitudes' is negative at frame {k}, face {f}")
    return {
        "V": V.astype(np.float64),
        "F": F.astype(np.int64),
        "N": int(n_arr),
        "times": times,
        "vectors": vec.astype(np.float64),
        "magnitudes": mag.astype(np.float64),
    }


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _index(x: object) -> bool:
    return _is_int(x) and abs(x) <= MAX_INDEX  # type: ignore[arg-type]


def _read_singularities(
    path: Path, N: int, times: np.ndarray, mesh: TriMesh
) -> tuple[list[dict[int, int]], np.ndarray]:
    """Prescribed singular vertices and loop indices per frame of ``singularities.json``."""
    d = read_json_file(path)
    if not isinstance(d, dict):
        raise InputError(f"{path}: expected a JSON object")
    if not _is_int(d.get("N")):
        raise InputError(f"{path}: key 'N' must be an integer")
    if d["N"] != N:
        raise InputError(f"{path}: N = {d['N']} but field.npz has N = {N} (N mismatch)")
    frames = d.get("frames")
    if not isinstance(frames, list) or len(frames) != len(times):
        got = len(frames) if isinstance(frames, list) else type(frames).__name__
        raise InputError(
            f"{path}: key 'frames' must list {len(times)} frames (as field.npz), got {got}"
        )
    nB, nV = mesh.n_boundary_loops, mesh.n_vertices
    sings: list[dict[int, int]] = []
    loops = np.zeros((len(times), nB), dtype=np.int64)
    for k, fr in enumerate(frames):
        where = f"{path}: frames[{k}]"
        if not isinstance(fr, dict):
            raise InputError(f"{where} must be an object")
        t = fr.get("t")
        if not (is_finite_number(t) and abs(t - times[k]) <= 1e-9):  # type: ignore[operator]
            raise InputError(f"{where}.t = {shown(t)} but field.npz has t = {times[k]:.6g}")
        sv = fr.get("singularities")
        if not isinstance(sv, list):
            raise InputError(f"{where}.singularities must be a list")
        s: dict[int, int] = {}
        for j, item in enumerate(sv):
            ok = isinstance(item, dict) and _is_int(item.get("vertex"))
            if not (ok and _index(item.get("index"))):
                raise InputError(
                    f"{where}.singularities[{j}] must be {{'vertex': int, 'index': int}} "
                    f"(|index| <= {MAX_INDEX})"
                )
            v = item["vertex"]
            if not 0 <= v < nV:
                raise InputError(f"{where}.singularities[{j}]: vertex {shown(v)} is not a mesh "
                                 "vertex")  # fmt: skip
            if item["index"] != 0:
                s[v] = item["index"]
        sings.append(s)
        bi = fr.get("boundary_indices", [])
        if not (isinstance(bi, list) and len(bi) == nB and all(_index(x) for x in bi)):
            raise InputError(
                f"{where}.boundary_indices must list {nB} integers (one per boundary loop, "
                f"|index| <= {MAX_INDEX})"
            )
        loops[k] = bi
    return sings, loops


def load_run(directory: str | Path, *, baseline: bool = False, report: bool = False) -> RenderInput:
    """Read a ``polarinterp run`` output directory.

    Parameters
    ----------
    directory : str or Path
    baseline : bool
        Also read ``baseline.npz`` (the linear baseline's frames); its absence is an
        error that says how to get it (:data:`BASELINE_HINT`).
    report : bool
        Also read ``report.json`` (needed for plots). Without it the report is still
        read when present, to check it agrees with the frames.

    Returns
    -------
    RenderInput

    Raises
    ------
    InputError
        A missing directory or file, a malformed file, or files that disagree.
    """
    d = Path(directory)
    if not d.is_dir():
        what = "is not a directory" if d.exists() else "does not exist"
        raise InputError(f"{d}: run output directory {what}")
    fpath = d / "field.npz"
    if not fpath.is_file():
        raise InputError(f"{fpath}: file not found (is {d} an output of polarinterp run?)")
    a = read_frames_npz(fpath)
    mesh = TriMesh(a["V"], a["F"], source=str(fpath))
    sings, loops = _read_singularities(d / "singularities.json", a["N"], a["times"], mesh)
    polar = FrameSeries("polar", a["N"], a["times"], a["vectors"], a["magnitudes"], sings, loops)
    rep = None
    rpath = d / "report.json"
    if report or rpath.is_file():
        rep = check_report(rpath, a["N"], polar.n_frames, int(a["V"].shape[0]),
                           int(a["F"].shape[0]))  # fmt: skip
        if report:  # what the plots read, before anything is drawn
            check_plot_fields(rpath, rep, polar.n_frames, int(a["V"].shape[0]))
    base = None
    if baseline:
        bpath = d / "baseline.npz"
        if not bpath.is_file():
            raise InputError(f"{bpath}: not found; --baseline needs it: {BASELINE_HINT}")
        b = read_frames_npz(bpath)
        if b["N"] != a["N"]:
            raise InputError(f"{bpath}: N = {b['N']} but field.npz has N = {a['N']} (N mismatch)")
        if not (
            b["F"].shape == a["F"].shape
            and np.array_equal(b["F"], a["F"])
            and np.array_equal(b["V"], a["V"])
        ):
            raise InputError(f"{bpath}: its mesh (keys 'V', 'F') is not field.npz's")
        if b["times"].shape != a["times"].shape or not np.allclose(b["times"], a["times"]):
            raise InputError(f"{bpath}: key 'times' differs from field.npz's")
        base = FrameSeries("linear baseline", b["N"], b["times"], b["vectors"], b["magnitudes"])
    return RenderInput(mesh, polar, base, rep, d)


def load_single(
    mesh_spec: str, field_path: str | Path, *, frame: int | None = None
) -> RenderInput:
    """One mesh (a file or a built-in name) and one field file (``.rawfield`` / ``.npz``).

    ``frame``: which frame of a run's ``field.npz`` (negative counts from the end;
    default the last), as ``polarinterp analyze --frame``.
    """
    from polarinterp.io.fields import load_field_frame

    mesh = TriMesh.load(mesh_spec)
    f, which, count = load_field_frame(mesh, field_path, frame=frame)
    from polarinterp.field import NRoSyField

    unit = NRoSyField(f.N, f.angles, np.ones(mesh.n_faces)).vectors(mesh)
    note = None if which is None else f"frame {which} of {count}"
    label = Path(field_path).name + ("" if note is None else f", {note}")  # the caption
    series = FrameSeries(label, f.N, None, unit[None], np.asarray(f.magnitudes)[None])
    return RenderInput(mesh, series, frame_note=note)
