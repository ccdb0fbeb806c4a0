"""Where a run's final frames go, and where a :class:`~polarinterp.run.Result` reads them.

The runner hands every final frame once, in order, to its *sinks*
(:class:`FrameSink`: ``put(k, angles, magnitudes)`` with a block of consecutive frames
starting at global frame ``k``): the metrics (:class:`polarinterp.run.metrics.FrameMetrics`),
the output files (:mod:`polarinterp.run.outputs`) and, for a run that keeps its frames,
a :class:`MemoryFrames`. A :class:`~polarinterp.run.Result` reads its frames from a
*store*:

=====================  ============================================================
store                  frames
=====================  ============================================================
:class:`MemoryFrames`  in memory, ``(n+1, |F|)`` angles and magnitudes (the Python API,
                       ``run_config`` without ``output``)
:class:`FileFrames`    read back from the ``field.npz`` the run wrote (``run_config``
                       with ``output``: ``polarinterp run``); angles recovered from the
                       stored vectors, ``atan2`` in the face bases (equal to the computed
                       angles to ~1e-15 rad, mod 2π)
:class:`NoFrames`      not kept (``keep_frames=False``): reading says so
=====================  ============================================================

Phases of a segment that need its frames twice (the synchronisation comes between the
reconstruction and the final angles) keep them in a :class:`PhiStore`: in memory, or in
a raw scratch file when the run streams.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from polarinterp.errors import InputError

__all__ = [
    "FileFrames",
    "FrameSink",
    "FrameStore",
    "MemoryFrames",
    "NoFrames",
    "PhiStore",
]


class FrameSink(Protocol):
    """Receives the final frames of a run, each once, in order."""

    label: str
    """Names its time in ``report.json`` ``timings``."""

    def put(self, k: int, angles: np.ndarray, magnitudes: np.ndarray) -> None:
        """Frames ``k .. k + len(angles) − 1``: angles and magnitudes ``(b, |F|)``.

        The arrays are not modified by the caller afterwards, so a sink may keep them
        (:class:`~polarinterp.run.background_sink.BackgroundSink` writes them later)."""

    def close(self) -> None:
        """After the last frame."""


class FrameStore(Protocol):
    """Random access to a run's frames."""

    n_frames: int

    def angles(self, k0: int, k1: int) -> np.ndarray:
        """``(k1 − k0, |F|)`` representative angles (rad)."""

    def magnitudes(self, k0: int, k1: int) -> np.ndarray:
        """``(k1 − k0, |F|)`` magnitudes."""


class MemoryFrames:
    """Every frame in memory: a sink and a store (``(n+1, |F|)`` float64 arrays)."""

    label = "frames"

    def __init__(self, n_frames: int, n_faces: int) -> None:
        self.n_frames = int(n_frames)
        self.all_angles = np.empty((n_frames, n_faces))
        self.all_magnitudes = np.empty((n_frames, n_faces))

    def put(self, k: int, angles: np.ndarray, magnitudes: np.ndarray) -> None:
        """Copy frames ``k ..``."""
        self.all_angles[k : k + len(angles)] = angles
        self.all_magnitudes[k : k + len(magnitudes)] = magnitudes

    def close(self) -> None:
        """Nothing."""

    def angles(self, k0: int, k1: int) -> np.ndarray:
        """A view of rows ``k0..k1−1``."""
        return self.all_angles[k0:k1]

    def magnitudes(self, k0: int, k1: int) -> np.ndarray:
        """A view of rows ``k0..k1−1``."""
        return self.all_magnitudes[k0:k1]


class NoFrames:
    """A run that kept no frames (metrics only): reading them raises."""

    def __init__(self, n_frames: int, why: str) -> None:
        self.n_frames, self.why = int(n_frames), why

    def angles(self, k0: int, k1: int) -> np.ndarray:
        """Raises :class:`~polarinterp.errors.InputError`."""
        raise InputError(self.why)

    magnitudes = angles


class FileFrames:
    """Frames read back from a ``field.npz`` written by the run (see the module notes).

    Parameters
    ----------
    path : Path
        The ``field.npz``.
    mesh : TriMesh
        For the face bases.
    """

    def __init__(self, path: Path, mesh: Any, n_frames: int) -> None:
        self.path, self.mesh, self.n_frames = Path(path), mesh, int(n_frames)

    def _rows(self, key: str, k0: int, k1: int) -> np.ndarray:
        from polarinterp.io.npz_stream import read_rows

        if not self.path.is_file():
            raise InputError(
                f"{self.path}: the frames of this run were streamed to this file, which no "
                "longer exists (the output directory was moved or removed)"
            )
        return read_rows(self.path, key, k0, k1)

    def angles(self, k0: int, k1: int) -> np.ndarray:
        """``atan2`` of the stored vectors in the face bases."""
        vec = np.asarray(self._rows("vectors", k0, k1), dtype=float)
        b1, b2 = self.mesh.face_bases
        x = np.einsum("kfi,fi->kf", vec, b1)
        y = np.einsum("kfi,fi->kf", vec, b2)
        return np.arctan2(y, x)

    def magnitudes(self, k0: int, k1: int) -> np.ndarray:
        """The stored magnitudes (float64)."""
        return np.asarray(self._rows("magnitudes", k0, k1), dtype=float)


class PhiStore:
    """A segment's reconstructed angles between the two passes over its frames.

    In memory, or (``scratch`` given) in a raw float64 file that is removed by
    :meth:`close`: written block by block in the first pass, read back in the second.
    """

    def __init__(self, n_frames: int, n_faces: int, scratch: Path | None = None) -> None:
        self.n_faces = int(n_faces)
        self.path = scratch
        self._mem = None if scratch is not None else np.empty((n_frames, n_faces))
        self._fh: Any = open(scratch, "w+b") if scratch is not None else None

    def rows(self, k0: int, k1: int) -> np.ndarray:
        """Where to compute rows ``k0..k1−1`` before :meth:`write`: in memory the store's
        own rows (written in place, :meth:`write` then copies nothing), else a new array."""
        if self._mem is not None:
            return self._mem[k0:k1]
        return np.empty((k1 - k0, self.n_faces))

    def write(self, k0: int, phi: np.ndarray) -> None:
        """Rows ``k0 .. k0 + len(phi) − 1``."""
        if self._mem is not None:
            dst = self._mem[k0 : k0 + len(phi)]
            if not (phi.base is self._mem and phi.ctypes.data == dst.ctypes.data):
                dst[...] = phi
            return
        a = np.ascontiguousarray(phi, dtype=np.float64)
        self._fh.seek(k0 * self.n_faces * 8)
        self._fh.write(memoryview(a.reshape(-1)).cast("B"))

    def read(self, k0: int, k1: int) -> np.ndarray:
        """Rows ``k0..k1−1`` (a copy)."""
        if self._mem is not None:
            return self._mem[k0:k1].copy()
        self._fh.flush()
        self._fh.seek(k0 * self.n_faces * 8)
        out = np.empty((k1 - k0, self.n_faces))
        got = self._fh.readinto(memoryview(out.reshape(-1)).cast("B"))
        if got != out.nbytes:
            raise OSError(f"{self.path}: short read of the scratch frames")
        return out

    def close(self) -> None:
        """Release the memory or remove the scratch file."""
        self._mem = None
        if self._fh is not None:
            self._fh.close()
            self._fh = None
            if self.path is not None:
                with contextlib.suppress(FileNotFoundError):
                    self.path.unlink()
