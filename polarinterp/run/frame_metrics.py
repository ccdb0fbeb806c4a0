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
from polarinterp.field.frame_indices import frame_indices
from polarinterp.mesh import TriMesh
from polarinterp.mesh.geometry import wrap_angle

__all__ = [
    "BaselineMetrics",
    "FrameMetrics",
    "StepStats",
    "angle_changes",
    "spike_ratio",
]


def angle_changes(N: int, angles: np.ndarray) -> np.ndarray:
    """Per-face angle change between consecutive frames mod ``2π/N``, ``(n, |F|)``.

    ``|wrap(N(φ_{k+1} − φ_k))| / N`` in ``[0, π/N]`` (rad), ``wrap`` into ``(−π, π]``.
    """
    a = np.asarray(angles, dtype=float)
    d = np.empty((max(a.shape[0] - 1, 0), *a.shape[1:]))
    np.subtract(a[1:], a[:-1], out=d)
    return _change_in_place(N, d)


def _change_in_place(N: int, d: np.ndarray) -> np.ndarray:
    """``d ← |wrap(N d)| / N`` in place: the change of an N-RoSy, mod ``2π/N``.

    The same number as ``|arg(exp(iN d))| / N`` without the complex exponential (30 ns
    per element, most of a frame's metrics): ``|d|`` itself where ``|N d| ≤ π`` (no
    rounding at all there), ``wrap_angle`` elsewhere; it differs from the exponential
    form by rounding only (``≤ 2 ulp(|N d|) / N``, ~1e-15 rad for changes of a few
    periods; ``tests/test_frame_indices.py``).
    """
    np.abs(d, out=d)  # |wrap(N d)| = |wrap(N |d|)|: wrap is odd (up to ±π, same size)
    out = d > np.pi / N
    if out.any():
        d[out] = np.abs(wrap_angle(d[out] * N)) / N
    return d


def _finite_frames(N: int, angles: np.ndarray, magnitudes: np.ndarray) -> np.ndarray:
    """``angles`` as a float ``(b, |F|)`` array; :class:`InputError` (from
    :class:`NRoSyField`, naming the face) on the first frame with a non-finite value."""
    a = np.asarray(angles, dtype=float)
    m = np.asarray(magnitudes, dtype=float)
    if not (np.isfinite(a).all() and np.isfinite(m).all()):
        for j in range(a.shape[0]):
            NRoSyField(N, a[j], m[j])  # raises for the first bad frame
    return a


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
        p = self.prev
        d = np.empty((a.shape[0] - (1 if p is None else 0), *a.shape[1:]))
        if p is None:
            np.subtract(a[1:], a[:-1], out=d)
        else:
            np.subtract(a[0], p, out=d[0])
            np.subtract(a[1:], a[:-1], out=d[1:])
        ch = _change_in_place(self.N, d)
        if ch.size:
            self.means += ch.mean(axis=1).tolist()
            self.maxes += ch.max(axis=1).tolist()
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
        bound += float(np.mean(_change_in_place(N, np.asarray(b - a, dtype=float))))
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


#: A step whose mean per-face change is below this (radians) changes nothing: the
#: frames' rounding (angles read back by ``atan2``, ~1e-15 rad a face) is far below it,
#: and no field is drawn, compared or exported finer (identical keyframes gave steps of
#: 1e-16 – 1e-15 rad and spike ratios of ~2000 from rounding over rounding).
CONSTANT_STEP = 1e-12


def spike_ratio(steps: Sequence[float] | np.ndarray) -> tuple[float, int | None]:
    """``(max / median, argmax)`` of per-step changes ``s_k`` (radians).

    ``(1, None)`` without steps, ``(1, k)`` when no step changes anything (every
    ``s_k ≤`` :data:`CONSTANT_STEP`), ``inf`` when the median step changes nothing but the
    largest does.
    """
    s = np.asarray(steps, dtype=float)
    if s.size == 0:
        return 1.0, None
    top, med = float(s.max()), float(np.median(s))
    k = int(np.argmax(s))
    if top <= CONSTANT_STEP:
        return 1.0, k
    return (top / med if med > CONSTANT_STEP else float("inf")), k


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
        a = _finite_frames(N, angles, magnitudes)
        got = frame_indices(mesh, N, a, first=k)
        holds = got.theorem_holds
        for j in range(a.shape[0]):
            kk = k + j
            gv = got.vertex[j]
            vi, bi, gi = self._prescribed(kk)
            ok_v = bool(np.array_equal(gv, vi))
            ok_b = bool(np.array_equal(got.boundary[j], bi))
            ok_g = bool(np.array_equal(got.generator[j], gi))
            th = int(vi.sum() + bi.sum()) == N * mesh.chi and bool(holds[j])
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
                    "n_singularities": int(np.count_nonzero(gv)),
                    "extra_singular_vertices": np.flatnonzero(gv != vi).tolist(),
                }
            )
            if kk in self.keys:
                self.key_angles[kk] = a[j].copy()
                err = NRoSyField.unit(N, a[j]).angle_error(self.keys[kk])
                self.key_err = max(self.key_err, float(err.max()))
        self.steps.add(a)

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
        a = _finite_frames(self.N, angles, magnitudes)
        got = frame_indices(self.mesh, self.N, a, first=k)
        self.counts += np.count_nonzero(got.vertex, axis=1).tolist()
        self.theorem &= bool(got.theorem_holds.all())
        for j in range(a.shape[0]):
            gv = got.vertex[j]
            if not (np.array_equal(gv, self.i0.vertex) or np.array_equal(gv, self.i1.vertex)):
                self.changes.append(k + j)
        self.zero_faces += int(np.count_nonzero(np.asarray(magnitudes) == 0))
        if len(a):
            if self.first is None:
                self.first = np.array(a[0], dtype=float)
            self.last = np.array(a[-1], dtype=float)
        self.steps.add(a)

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
