"""The files of ``polarinterp run`` (the output contract, ``docs/run.md``).

``write_outputs(res, directory)`` writes into an existing (temporary) directory:

* ``field.npz`` — ``V`` (|V|,3) float64, ``F`` (|F|,3) int64, ``N`` int64,
  ``times`` (n+1,) float64, ``vectors`` (n+1,|F|,3) (a unit representative
  tangent vector per face and frame; the N-RoSy is its rotations by 2πk/N about the
  face normal) and ``magnitudes`` (n+1,|F|), both of ``output.dtype`` (float64, or
  float32: half the file); the entries stored, or deflated with ``output.compress``
  (the bytes of ``numpy.savez`` / ``numpy.savez_compressed``);
* ``singularities.json`` — ``{"N", "frames": [{"t", "singularities": [{"vertex",
  "index"}], "boundary_indices", "generator_indices"}], "matching": [{"from", "to",
  "amount"}]}``: the prescribed integer index numerators (index = numerator / N);
  ``from``/``to`` are ``{"vertex": v}`` or ``{"loop": b}`` (boundary loop number in
  mesh loop order); with several keyframe segments each transfer has a ``"segment"``;
* ``report.json`` — :func:`polarinterp.run.report.build_report`;
* ``frames/frame_0000.rawfield …`` (``rawfield=True``) — Directional's format, all N
  vectors per face, scaled by the magnitudes (unit where a magnitude is 0);
* ``baseline.npz`` (``baseline_frames=True``) — the linear baseline
  :math:`(1-t)w^0 + t w^1` of every keyframe interval on the power form
  (:func:`polarinterp.run.baseline.linear_baseline`, the baseline the report's
  metrics measure), with the keys and shapes of ``field.npz``; where the power form
  vanishes the magnitude is 0 (and the vector that of angle 0).

Both ``.npz`` files are written frame by frame (:class:`FrameNpzWriter`, a frame sink of
the runner, :mod:`polarinterp.run.frames`): a streamed run (``run_config(...,
output=DIR)``, what ``polarinterp run`` does) never holds ``vectors``; for a result in
memory, :func:`write_outputs` feeds the same writers from its frames. Use either inside
:func:`polarinterp.io.atomic.atomic_output_dir` so a failed run leaves no half-written
output directory.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField
from polarinterp.run.progress import NullProgress, Progress
from polarinterp.run.report import build_report, jsonable
from polarinterp.run.result import Result

__all__ = [
    "DTYPES",
    "FrameNpzWriter",
    "RawfieldWriter",
    "baseline_arrays",
    "field_arrays",
    "singularities_dict",
    "write_json",
    "write_outputs",
]

#: ``output.dtype`` → the numpy dtype of ``vectors`` and ``magnitudes``.
DTYPES = {"float64": np.float64, "float32": np.float32}


def unit_vectors(mesh: Any, N: int, angles: np.ndarray) -> np.ndarray:
    """``NRoSyField.unit(N, angles).vectors(mesh)`` ``(|F|, 3)``, the same bits.

    ``cos φ · B1 + sin φ · B2`` without the field's unit magnitudes (a product by
    1.0 is exact) and its checks but one: non-finite angles raise the field's own
    :class:`InputError`. 0.06 s less per 51 frames of 100k faces.
    """
    a = np.asarray(angles, dtype=float)
    if a.ndim != 1 or not np.isfinite(a).all():
        NRoSyField.unit(N, a)  # raises, naming the first bad face
    b1, b2 = mesh.face_bases
    out = np.cos(a)[:, None] * b1
    out += np.sin(a)[:, None] * b2
    return out


class FrameNpzWriter:
    """``field.npz`` / ``baseline.npz`` written frame by frame (a frame sink).

    ``V``, ``F``, ``N`` and ``times`` at once; ``vectors`` as the frames come
    (:meth:`put`: unit vectors of the angles, ``NRoSyField.unit(N, a).vectors(mesh)``,
    per frame); ``magnitudes`` spooled next to the file and copied in by :meth:`close`.
    No array of ``(n+1, |F|)`` is held. On an exception call :meth:`abort`.

    Parameters
    ----------
    path : Path
    mesh : TriMesh
    N : int
    times : (n+1,) float
    dtype : {"float64", "float32"}
    compress : bool
    label : str
        Its key in ``report.json`` ``timings`` (``output.field.npz``).
    """

    def __init__(self, path: Path, mesh: Any, N: int, times: np.ndarray, *,
                 dtype: str = "float64", compress: bool = False,
                 label: str | None = None) -> None:  # fmt: skip
        from polarinterp.io.npz_stream import NpzStreamWriter, RowSpool

        self.path, self.mesh, self.N = Path(path), mesh, int(N)
        self.label = label or f"output.{self.path.name}"
        if dtype not in DTYPES:
            raise InputError(f"output dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
        dt = np.dtype(DTYPES[dtype])
        n1, nF = len(times), mesh.n_faces
        self._stack = contextlib.ExitStack()
        self._npz = NpzStreamWriter(self.path, compress=compress)
        try:
            self._npz.add("V", np.asarray(mesh.V, dtype=np.float64))
            self._npz.add("F", np.asarray(mesh.F, dtype=np.int64))
            self._npz.add("N", np.asarray(N, dtype=np.int64))
            self._npz.add("times", np.asarray(times, dtype=np.float64))
            self._rows = self._stack.enter_context(self._npz.rows("vectors", (n1, nF, 3), dt))
            self._mags = RowSpool(self.path.with_name(f".{self.path.name}.magnitudes.tmp"),
                                  (n1, nF), dt)  # fmt: skip
        except BaseException:  # the caller has no writer to abort: close what is open
            self._close_unfinished()
            raise
        self.closed = False

    def put(self, k: int, angles: np.ndarray, magnitudes: np.ndarray) -> None:
        """Frames ``k ..`` (in order)."""
        for j in range(len(angles)):
            self._rows.write(unit_vectors(self.mesh, self.N, angles[j])[None])
        self._mags.write(np.asarray(magnitudes, dtype=np.float64))

    def close(self) -> None:
        """Finish ``vectors``, copy ``magnitudes`` in, close the archive."""
        if self.closed:
            return
        self._stack.close()
        self._npz.add_spool("magnitudes", self._mags)
        self._npz.close()
        self.closed = True

    def abort(self) -> None:
        """Drop the spool and close the (incomplete) archive without checks."""
        self._mags.discard()
        if not self.closed:
            self.closed = True
            self._close_unfinished()

    def _close_unfinished(self) -> None:
        """Close the ``vectors`` entry and the archive, however few rows were written."""
        try:
            with contextlib.suppress(ValueError):  # fewer rows than announced: expected
                self._stack.close()
        finally:
            self._npz.close()


class RawfieldWriter:
    """``frames/frame_NNNN.rawfield`` per frame (Directional's format; a frame sink)."""

    label = "output.rawfield"

    def __init__(self, directory: Path, mesh: Any, N: int) -> None:
        self.dir, self.mesh, self.N = Path(directory), mesh, int(N)
        self.dir.mkdir(exist_ok=True)
        self.written: list[Path] = []

    def put(self, k: int, angles: np.ndarray, magnitudes: np.ndarray) -> None:
        """Frames ``k ..``: all N vectors per face, scaled (unit where a magnitude is 0)."""
        from polarinterp.io.rawfield import write_rawfield

        for j in range(len(angles)):
            mags = np.where(magnitudes[j] > 0, magnitudes[j], 1.0)
            path = self.dir / f"frame_{k + j:04d}.rawfield"
            write_rawfield(path, NRoSyField(self.N, angles[j], mags).all_vectors(self.mesh))
            self.written.append(path)

    def close(self) -> None:
        """Nothing."""


def field_arrays(res: Result, progress: Progress | None = None) -> dict[str, np.ndarray]:
    """The arrays of ``field.npz`` in memory, float64 (``progress`` sees every frame).

    What :func:`write_outputs` writes frame by frame; this whole-array form is for
    inspection and tests.
    """
    progress = progress or NullProgress()
    mesh = res.mesh
    vectors = np.empty((res.n_frames, mesh.n_faces, 3))
    for k in range(res.n_frames):
        progress.frame("field.npz", k, res.n_frames)
        vectors[k] = NRoSyField.unit(res.N, res.frame_angles(k, k + 1)[0]).vectors(mesh)
    progress.frame("field.npz", res.n_frames, res.n_frames)
    return {
        "V": np.asarray(mesh.V, dtype=np.float64),
        "F": np.asarray(mesh.F, dtype=np.int64),
        "N": np.asarray(res.N, dtype=np.int64),
        "times": np.asarray(res.times, dtype=np.float64),
        "vectors": vectors,
        "magnitudes": np.asarray(res.magnitudes, dtype=np.float64),
    }


def _baseline_frames(
    res: Result, s: int, k0: int, k1: int, powers: dict[int, Any] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Local frames ``k0..k1−1`` of segment ``s`` of the linear baseline (``powers``: the
    keyframes' power forms by segment, filled on first use, for calls block by block)."""
    from polarinterp.run.baseline import linear_baseline

    seg = res.segments[s]
    n = seg.last - seg.first
    f0, f1 = res.keyframes[s], res.keyframes[s + 1]
    if powers is not None and s not in powers:
        powers[s] = (f0.power(), f1.power())
    return linear_baseline(f0, f1, (np.arange(n + 1) / n)[k0:k1],
                           powers=None if powers is None else powers[s])  # fmt: skip


def baseline_arrays(res: Result) -> dict[str, np.ndarray]:
    """The arrays of ``baseline.npz`` in memory: the linear baseline, laid out as ``field.npz``."""
    mesh = res.mesh
    angles = np.empty((res.n_frames, mesh.n_faces))
    mags = np.empty((res.n_frames, mesh.n_faces))
    for s, seg in enumerate(res.segments):
        a, m = _baseline_frames(res, s, 0, seg.last - seg.first + 1)
        angles[seg.first : seg.last + 1], mags[seg.first : seg.last + 1] = a, m
    vectors = np.stack([NRoSyField.unit(res.N, a).vectors(mesh) for a in angles])
    return {
        "V": np.asarray(mesh.V, dtype=np.float64),
        "F": np.asarray(mesh.F, dtype=np.int64),
        "N": np.asarray(res.N, dtype=np.int64),
        "times": np.asarray(res.times, dtype=np.float64),
        "vectors": vectors,
        "magnitudes": mags,
    }


def singularities_dict(res: Result) -> dict[str, Any]:
    """The content of ``singularities.json``."""
    return {"N": int(res.N), "frames": res.frames_dict(), "matching": res.matching()}


def write_json(path: Path, data: Any) -> None:
    """Strict JSON (non-finite numbers as ``null``), indented, newline-terminated."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(jsonable(data), fh, indent=2, allow_nan=False)
        fh.write("\n")


def output_options(res: Result, **given: Any) -> dict[str, Any]:
    """``dtype``, ``compress``, ``rawfield``, ``baseline_frames``: given, else the config's."""
    out = getattr(res.resolved, "output", None)
    defaults = {"dtype": "float64", "compress": False, "rawfield": False, "baseline_frames": False}
    return {
        k: (given[k] if given.get(k) is not None else getattr(out, k, d))
        for k, d in defaults.items()
    }


def write_outputs(
    res: Result,
    directory: str | Path,
    *,
    rawfield: bool | None = None,
    baseline_frames: bool | None = None,
    dtype: str | None = None,
    compress: bool | None = None,
    progress: Progress | None = None,
) -> list[Path]:
    """Write every output file of a result in memory into ``directory`` (which must exist).

    A run of :func:`~polarinterp.run.run_config` with ``output`` wrote its files as it
    went; this is for results that hold their frames (the Python API, ``run_config``
    without ``output``). The files are the same (same writers, frame by frame).

    Parameters
    ----------
    res : Result
    directory : str or Path
    rawfield : bool, optional
        Also write ``frames/frame_NNNN.rawfield`` (default: the config's
        ``output.rawfield``, else no).
    baseline_frames : bool, optional
        Also write ``baseline.npz`` (default: the config's ``output.baseline_frames``).
    dtype : {"float64", "float32"}, optional
        Of ``vectors`` and ``magnitudes`` (default: the config's ``output.dtype``).
    compress : bool, optional
        Deflate the ``.npz`` entries (default: the config's ``output.compress``).
    progress : Progress, optional

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    InputError
        ``res`` was streamed to files already, or kept no frames.
    """
    from polarinterp.run.frames import NoFrames

    if res.output is not None:
        raise InputError(
            f"this result was streamed to {res.output} as it ran; its files are there"
        )
    if isinstance(res.frames, NoFrames):
        raise InputError(res.frames.why)
    progress = progress or NullProgress()
    opts = output_options(res, rawfield=rawfield, baseline_frames=baseline_frames,
                          dtype=dtype, compress=compress)  # fmt: skip
    out = Path(directory)
    written = [out / "field.npz"]
    sinks: list[Any] = [FrameNpzWriter(written[0], res.mesh, res.N, res.times,
                                       dtype=opts["dtype"], compress=opts["compress"])]  # fmt: skip
    if opts["rawfield"]:
        sinks.append(RawfieldWriter(out / "frames", res.mesh, res.N))
    try:
        for k0 in range(0, res.n_frames, 16):
            k1 = min(res.n_frames, k0 + 16)
            progress.frame("writing", k0, res.n_frames)
            a, m = res.frame_angles(k0, k1), res.frame_magnitudes(k0, k1)
            for sink in sinks:
                sink.put(k0, a, m)
        for sink in sinks:
            sink.close()
        if opts["baseline_frames"]:
            written.append(out / "baseline.npz")
            write_baseline_npz(res, written[-1], dtype=opts["dtype"], compress=opts["compress"])
    except BaseException:
        for sink in sinks:
            if isinstance(sink, FrameNpzWriter):
                sink.abort()
        raise
    progress.frame("writing", res.n_frames, res.n_frames)
    write_json(out / "singularities.json", singularities_dict(res))
    write_json(out / "report.json", build_report(res))
    written += [out / "singularities.json", out / "report.json"]
    written += [p for s in sinks if isinstance(s, RawfieldWriter) for p in s.written]
    return written


def write_baseline_npz(res: Result, path: Path, *, dtype: str = "float64",
                       compress: bool = False, block: int = 16,
                       metrics: list[Any] | None = None) -> float:  # fmt: skip
    """``baseline.npz`` frame by frame; with ``metrics`` (a ``BaselineMetrics`` per segment)
    they take the same frames. Returns the seconds spent writing (not computing)."""
    writer = FrameNpzWriter(path, res.mesh, res.N, res.times, dtype=dtype, compress=compress)
    spent = 0.0
    last = len(res.segments) - 1
    powers: dict[int, Any] = {}
    try:
        for s, seg in enumerate(res.segments):
            n = seg.last - seg.first
            for k0 in range(0, n + 1, block):
                k1 = min(n + 1, k0 + block)
                a, m = _baseline_frames(res, s, k0, k1, powers)
                if metrics is not None:
                    metrics[s].put(k0, a, m)
                # a shared keyframe is the later segment's frame 0 (as baseline_arrays)
                stop = k1 - k0 - (1 if (s < last and k1 == n + 1) else 0)
                t = time.perf_counter()
                writer.put(seg.first + k0, a[:stop], m[:stop])
                spent += time.perf_counter() - t
        t = time.perf_counter()
        writer.close()
        spent += time.perf_counter() - t
    except BaseException:
        writer.abort()
        raise
    return spent
