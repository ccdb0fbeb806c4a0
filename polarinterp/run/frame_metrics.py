"""The quality metrics of a run computed frame by frame (:mod:`polarinterp.run.metrics`).

:class:`FrameMetrics` (the output's metrics, :func:`polarinterp.run.metrics.evaluate`)
and :class:`BaselineMetrics` (the linear baseline's,
:func:`polarinterp.run.metrics.baseline_metrics`) are frame sinks: they take the frames
once, in order, in blocks, and keep O(1) numbers per frame and the frame before (for the
angle change), so a streamed run computes its metrics without holding its frames.
:class:`StepStats` is the per-step angle change they share.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from polarinterp.field import NRoSyField, field_indices
from polarinterp.mesh import TriMesh

__all__ = [
    "BaselineMetrics",
    "FrameMetrics",
    "StepStats",
    "angle_changes",
    "spike_ratio",
]


def angle_changes(N: int, angles: np.ndarray) -> np.ndarray:
    """Per-face angle change between consecutive frames mod ``2π/N``, ``(n, |F|)``."""
    d = np.diff(angles, axis=0)
    return np.abs(np.angle(np.exp(1j * N * d))) / N


class StepStats:
    """Per-step angle changes of a sequence fed frame by frame (no frames kept).

    :meth:`add` takes consecutive frames (a block at a time); per step ``k → k+1`` it
    keeps the mean and max over faces of the change mod ``2π/N``
    (:func:`angle_changes`), and their sum for the overall mean.
    """

    def __init__(self, N: int) -> None:
        self.N = int(N)
        self.prev: np.ndarray | None = None
        self.means: list[float] = []
        self.maxes: list[float] = []
        self.total = 0.0
        self.count = 0

    def add(self, angles: np.ndarray) -> None:
        """Frames ``(b, |F|)`` following the last one added."""
        a = np.asarray(angles, dtype=float)
        if a.shape[0] == 0:
            return
        seq = a if self.prev is None else np.concatenate([self.prev[None, :], a])
        ch = angle_changes(self.N, seq)
        if ch.size:
            self.means += [float(x) for x in ch.mean(axis=1)]
            self.maxes += [float(x) for x in ch.max(axis=1)]
            self.total += float(ch.sum())
            self.count += ch.size
        self.prev = a[-1].copy()

    def smoothness(self) -> dict[str, Any]:
        """``mean_angle_change``, ``max_angle_change``, ``per_step_mean``, ``per_step_max``."""
        if not self.count:
            return {
                "mean_angle_change": 0.0,
                "max_angle_change": 0.0,
                "per_step_mean": [],
                "per_step_max": [],
            }
        return {
            "mean_angle_change": self.total / self.count,
            "max_angle_change": max(self.maxes),
            "per_step_mean": list(self.means),
            "per_step_max": list(self.maxes),
        }

    def temporal(
        self,
        key_angles: Sequence[np.ndarray],
        *,
        excluded_steps: Sequence[int] = (),
    ) -> dict[str, Any]:
        """:func:`temporal_metrics` of the sequence; ``key_angles``: its keyframes' frames."""
        return _temporal(self.N, np.asarray(self.means), self.maxes, key_angles, excluded_steps)


def _temporal(
    N: int,
    s: np.ndarray,
    maxes: Sequence[float],
    key_angles: Sequence[np.ndarray],
    excluded_steps: Sequence[int],
) -> dict[str, Any]:
    n = s.shape[0]
    bound = 0.0
    for a, b in itertools.pairwise(key_angles):
        bound += float(np.mean(np.abs(np.angle(np.exp(1j * N * (b - a)))))) / N
    excl = sorted({int(k) for k in excluded_steps if 0 <= int(k) < n})
    keep = np.setdiff1d(np.arange(n), excl)
    ratio, step = spike_ratio(s[keep])
    ratio_all, _ = spike_ratio(s)
    return {
        "per_step_mean": [float(x) for x in s],
        "per_step_max": [float(x) for x in maxes] if n else [],
        "median_step": float(np.median(s[keep])) if keep.size else 0.0,
        "spike_ratio": ratio,
        "spike_step": int(keep[step]) if step is not None else None,
        "spike_ratio_all": ratio_all,
        "excluded_steps": excl,
        "total_variation": float(s.sum()),
        "total_variation_lower_bound": bound,
    }


def spike_ratio(steps: Sequence[float] | np.ndarray) -> tuple[float, int | None]:
    """``(max / median, argmax)`` of per-step changes ``s_k``.

    ``(1, None)`` without steps, ``(1, k)`` when no step changes anything, ``inf`` when
    the median step is 0 but the largest is not.
    """
    s = np.asarray(steps, dtype=float)
    if s.size == 0:
        return 1.0, None
    top, med = float(s.max()), float(np.median(s))
    k = int(np.argmax(s))
    if top <= 1e-15:
        return 1.0, k
    return (top / med if med > 0.0 else float("inf")), k


class FrameMetrics:
    """The metrics of :func:`evaluate`, computed while the frames go by (a frame sink).

    Feed each segment's prescription (:meth:`prescribe`) before its frames, then every
    frame once, in order (:meth:`put`, blocks of consecutive frames); :meth:`result`
    gives :func:`evaluate`'s dict. Per frame it keeps O(1) numbers and the frame before
    (for the angle change), so its memory does not grow with ``n·|F|``.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    times : (n+1,) float
    keyframe_frames : sequence of int
    keyframes : sequence of NRoSyField
    """

    label = "metrics"

    def __init__(
        self,
        mesh: TriMesh,
        N: int,
        times: np.ndarray,
        keyframe_frames: Sequence[int],
        keyframes: Sequence[NRoSyField],
    ) -> None:
        self.mesh, self.N, self.times = mesh, int(N), np.asarray(times, dtype=float)
        self.keys = {int(k): f for k, f in zip(keyframe_frames, keyframes, strict=True)}
        self.key_angles: dict[int, np.ndarray] = {}
        self.key_err = 0.0
        self.frames: list[dict[str, Any]] = []
        self.mismatched: list[int] = []
        self.theorem = True
        self.steps = StepStats(N)
        self._presc: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []

    def prescribe(
        self, first: int, vertex: np.ndarray, boundary: np.ndarray, generator: np.ndarray
    ) -> None:
        """The prescribed indices of frames ``first .. first + len(vertex) − 1``."""
        self._presc.append((int(first), vertex, boundary, generator))

    def _prescribed(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        for first, vi, bi, gi in reversed(self._presc):
            if first <= k < first + len(vi):
                return vi[k - first], bi[k - first], gi[k - first]
        raise KeyError(f"frame {k} has no prescription")

    def put(self, k: int, angles: np.ndarray, magnitudes: np.ndarray) -> None:
        """Frames ``k .. k + len(angles) − 1``."""
        mesh, N = self.mesh, self.N
        for j in range(len(angles)):
            kk = k + j
            f = NRoSyField(N, angles[j].copy(), magnitudes[j].copy())
            _, got = field_indices(mesh, f)
            vi, bi, gi = self._prescribed(kk)
            ok_v = bool(np.array_equal(got.vertex, vi))
            ok_b = bool(np.array_equal(got.boundary, bi))
            ok_g = bool(np.array_equal(got.generator, gi))
            th = int(vi.sum() + bi.sum()) == N * mesh.chi and got.theorem_holds
            self.theorem &= th
            if not (ok_v and ok_b and ok_g):
                self.mismatched.append(kk)
            self.frames.append(
                {
                    "t": float(self.times[kk]),
                    "vertex_match": ok_v,
                    "boundary_match": ok_b,
                    "generator_match": ok_g,
                    "index_theorem": th,
                    "n_singularities": int(np.count_nonzero(got.vertex)),
                    "extra_singular_vertices": [
                        int(v) for v in np.flatnonzero(got.vertex != vi)
                    ],
                }
            )
            if kk in self.keys:
                self.key_angles[kk] = angles[j].copy()
                self.key_err = max(self.key_err, float(f.angle_error(self.keys[kk]).max()))
        self.steps.add(angles)

    def close(self) -> None:
        """Nothing."""

    def result(
        self, reproduction_error: float, forced: Sequence[dict[str, int]]
    ) -> dict[str, Any]:
        """:func:`evaluate`'s dict once every frame was added."""
        out: dict[str, Any] = {
            "singularities_match": not self.mismatched,
            "mismatched_frames": list(self.mismatched),
            "index_theorem": bool(self.theorem),
            "keyframe_error": self.key_err,
            "reproduction_error": reproduction_error,
            "frames": self.frames,
        }
        out.update(self.steps.smoothness())
        keys = [self.key_angles[k] for k in sorted(self.keys)]
        out.update(
            self.steps.temporal(keys, excluded_steps=[int(fc["frame"]) - 1 for fc in forced])
        )
        out["forced_generator_changes"] = list(forced)
        return out


class BaselineMetrics:
    """:func:`baseline_metrics` of one segment, fed frame by frame (:meth:`put`).

    Parameters
    ----------
    mesh : TriMesh
    field0, field1 : NRoSyField
        The segment's keyframes.
    """

    label = "baseline"

    def __init__(self, mesh: TriMesh, field0: NRoSyField, field1: NRoSyField) -> None:
        self.mesh, self.N = mesh, field0.N
        self.i0 = field_indices(mesh, field0)[1]
        self.i1 = field_indices(mesh, field1)[1]
        self.counts: list[int] = []
        self.changes: list[int] = []
        self.theorem = True
        self.zero_faces = 0
        self.steps = StepStats(field0.N)
        self.first: np.ndarray | None = None
        self.last: np.ndarray | None = None
        self.k = 0

    def put(self, k: int, angles: np.ndarray, magnitudes: np.ndarray) -> None:
        """Frames ``k ..`` of the segment (local numbers) of ``(1−t)w⁰ + t w¹``."""
        for j in range(len(angles)):
            f = NRoSyField(self.N, angles[j], np.where(magnitudes[j] > 0, magnitudes[j], 0.0))
            _, got = field_indices(self.mesh, f)
            self.counts.append(int(np.count_nonzero(got.vertex)))
            self.theorem &= got.theorem_holds
            if not (
                np.array_equal(got.vertex, self.i0.vertex)
                or np.array_equal(got.vertex, self.i1.vertex)
            ):
                self.changes.append(k + j)
        self.zero_faces += int(np.count_nonzero(np.asarray(magnitudes) == 0))
        if len(angles):
            if self.first is None:
                self.first = np.array(angles[0], dtype=float)
            self.last = np.array(angles[-1], dtype=float)
        self.steps.add(angles)

    def close(self) -> None:
        """Nothing."""

    def result(self) -> dict[str, Any]:
        """:func:`baseline_metrics`'s dict."""
        out: dict[str, Any] = {
            "n_singularities": self.counts,
            "topology_changes": self.changes,
            "index_theorem": bool(self.theorem),
            "zero_faces": self.zero_faces,
        }
        out.update(self.steps.smoothness())
        keys = [a for a in (self.first, self.last) if a is not None]
        out.update(self.steps.temporal(keys))
        return out
