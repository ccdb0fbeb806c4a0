r"""Quality metrics of an interpolated sequence (``docs/run.md``, "What right means").

For every frame:

* the singularities recomputed from the output field by principal matching equal the
  prescribed ones (interior vertices, loops, generators);
* the index theorem :math:`\sum I_v + \sum I_b = Nχ` holds;

and for the sequence:

* frames ``0`` and ``n`` (every keyframe) equal the keyframes up to N-symmetry;
* temporal smoothness: mean and max per-face angle change (mod :math:`2π/N`) between
  consecutive frames, per step and overall;
* continuity in time (:func:`temporal_metrics`, ``docs/continuity.md``): with
  :math:`s_k` the mean over faces of the angle change from frame ``k`` to ``k+1``, the
  *spike ratio* :math:`\max_k s_k / \operatorname{median}_k s_k` (a "pop", the whole
  field turning in one step, shows as a ratio far above 1; steps with a forced generator
  change are left out of it and reported), the *total variation* :math:`\sum_k s_k` and
  its lower bound :math:`\operatorname{mean}_f |\arg((z_n/z_0)^N)|/N` (summed over the
  keyframe intervals): no sequence through the keyframes is shorter.

:func:`baseline_metrics` gives the same numbers for the linear power-form baseline,
which has no prescription: it reports how many singularities each frame has and how
many frames differ from the topology of both keyframes.

Principal matching can only recover prescribed indices when the interpolated
connection satisfies :math:`|θ_e| < π/N` on every edge; the detail interpolators'
legalisation (:mod:`polarinterp.numerics.legalize`) restores it where eq. 6 and 8
break it, and frames where it cannot are reported here as mismatched.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from polarinterp.field import NRoSyField, field_indices
from polarinterp.mesh import TriMesh
from polarinterp.run.baseline import linear_baseline
from polarinterp.run.result import Result

__all__ = [
    "SPIKE_WARNING",
    "angle_changes",
    "baseline_metrics",
    "evaluate",
    "forced_change_note",
    "spike_ratio",
    "spike_warning",
    "temporal_metrics",
]

#: Spike ratio above which a run warns (``report.json`` ``warnings``, ``polarinterp run``).
SPIKE_WARNING = 3.0


def angle_changes(N: int, angles: np.ndarray) -> np.ndarray:
    """Per-face angle change between consecutive frames mod ``2π/N``, ``(n, |F|)``."""
    d = np.diff(angles, axis=0)
    return np.abs(np.angle(np.exp(1j * N * d))) / N


def _smoothness(N: int, angles: np.ndarray) -> dict[str, Any]:
    ch = angle_changes(N, angles)
    if ch.size == 0:
        return {
            "mean_angle_change": 0.0,
            "max_angle_change": 0.0,
            "per_step_mean": [],
            "per_step_max": [],
        }
    return {
        "mean_angle_change": float(ch.mean()),
        "max_angle_change": float(ch.max()),
        "per_step_mean": [float(x) for x in ch.mean(axis=1)],
        "per_step_max": [float(x) for x in ch.max(axis=1)],
    }


def temporal_metrics(
    N: int,
    angles: np.ndarray,
    *,
    key_frames: Sequence[int] | None = None,
    excluded_steps: Sequence[int] = (),
) -> dict[str, Any]:
    """Continuity in time of a sequence of N-RoSy frames.

    Parameters
    ----------
    N : int
    angles : (n+1, |F|) float
        Representative angle per face and frame (rad).
    key_frames : sequence of int, optional
        Frames of the keyframes (default ``[0, n]``): the lower bound is summed over
        the intervals between them.
    excluded_steps : sequence of int
        Steps ``k`` (frame ``k → k+1``) left out of the spike ratio (forced generator
        changes).

    Returns
    -------
    dict
        ``per_step_mean``, ``per_step_max`` (rad, ``n`` values), ``median_step``,
        ``spike_ratio`` (largest / median step over the steps not excluded; ``1`` for a
        constant sequence, ``inf`` when the median is 0 but a step is not),
        ``spike_step`` (its step), ``spike_ratio_all`` (over every step),
        ``excluded_steps``, ``total_variation`` (``Σ_k s_k``, rad) and
        ``total_variation_lower_bound`` (rad).
    """
    ang = np.asarray(angles, dtype=float)
    n = ang.shape[0] - 1
    ch = angle_changes(N, ang)
    s = ch.mean(axis=1) if ch.size else np.zeros(n)
    kf = [0, n] if key_frames is None else [int(k) for k in key_frames]
    bound = 0.0
    for a, b in itertools.pairwise(kf):
        bound += float(np.mean(np.abs(np.angle(np.exp(1j * N * (ang[b] - ang[a])))))) / N
    excl = sorted({int(k) for k in excluded_steps if 0 <= int(k) < n})
    keep = np.setdiff1d(np.arange(n), excl)
    ratio, step = spike_ratio(s[keep])
    ratio_all, _ = spike_ratio(s)
    return {
        "per_step_mean": [float(x) for x in s],
        "per_step_max": [float(x) for x in ch.max(axis=1)] if ch.size else [0.0] * n,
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


def forced_change_note(metrics: dict[str, Any]) -> str | None:
    """One sentence naming the frames of forced generator changes (``None`` without any).

    ``polarinterp run`` prints it as ``polarinterp: note: …``.
    """
    forced = metrics.get("forced_generator_changes") or []
    if not forced:
        return None
    frames = sorted({int(f["frame"]) for f in forced})
    return (
        f"{len(forced)} forced generator change(s) turn the whole field at frame(s) "
        f"{', '.join(map(str, frames))} (the keyframes' generator indices differ by more "
        "than the singularities' crossings explain; splatter option generator_changes: "
        "pair makes them continuous)"
    )


def spike_warning(metrics: dict[str, Any], what: str = "polar") -> str | None:
    """One sentence when ``metrics["spike_ratio"]`` exceeds :data:`SPIKE_WARNING`.

    ``what`` names the interpolant (the pipeline). ``None`` when the ratio is absent or
    not above the threshold.
    """
    r = metrics.get("spike_ratio")
    if r is None or r <= SPIKE_WARNING:
        return None
    k = metrics.get("spike_step")
    return (
        f"{what} interpolant is not continuous in time: step {k} -> "
        f"{None if k is None else k + 1} changes the field {r:.1f}x the median step "
        f"(spike ratio > {SPIKE_WARNING:g})"
    )


def evaluate(result: Result) -> dict[str, Any]:
    """Metrics of a run (plain data, for ``report.json``).

    Parameters
    ----------
    result : Result
        Its keyframes are compared with the frames at ``result.keyframe_frames``.

    Returns
    -------
    dict
        ``singularities_match`` (all frames), ``mismatched_frames`` (list of frame
        numbers), ``index_theorem`` (all frames), ``keyframe_error`` (rad), smoothness
        numbers, the continuity numbers of :func:`temporal_metrics` (steps of
        ``result.forced_generator_changes`` excluded from the spike ratio),
        ``forced_generator_changes``, and per-frame ``frames`` details.
    """
    mesh, interp = result.mesh, result
    N = interp.N
    frames = []
    mismatched = []
    theorem = True
    for k in range(interp.n_frames):
        _, got = field_indices(mesh, interp.field(k))
        ok_v = bool(np.array_equal(got.vertex, interp.vertex_indices[k]))
        ok_b = bool(np.array_equal(got.boundary, interp.boundary_indices[k]))
        ok_g = bool(np.array_equal(got.generator, interp.generator_indices[k]))
        s = int(interp.vertex_indices[k].sum() + interp.boundary_indices[k].sum())
        th = s == N * mesh.chi and got.theorem_holds
        theorem &= th
        if not (ok_v and ok_b and ok_g):
            mismatched.append(k)
        frames.append(
            {
                "t": float(interp.times[k]),
                "vertex_match": ok_v,
                "boundary_match": ok_b,
                "generator_match": ok_g,
                "index_theorem": th,
                "n_singularities": int(np.count_nonzero(got.vertex)),
                "extra_singular_vertices": [
                    int(v) for v in np.flatnonzero(got.vertex != interp.vertex_indices[k])
                ],
            }
        )
    key_err = 0.0
    for kf, f in zip(interp.keyframe_frames, result.keyframes, strict=True):
        key_err = max(key_err, float(interp.field(kf).angle_error(f).max()))
    out: dict[str, Any] = {
        "singularities_match": not mismatched,
        "mismatched_frames": mismatched,
        "index_theorem": bool(theorem),
        "keyframe_error": key_err,
        "reproduction_error": max((s.reproduction_error for s in result.segments), default=0.0),
        "frames": frames,
    }
    out.update(_smoothness(N, interp.angles))
    forced = result.forced_generator_changes
    out.update(
        temporal_metrics(
            N,
            interp.angles,
            key_frames=interp.keyframe_frames,
            excluded_steps=[int(fc["frame"]) - 1 for fc in forced],
        )
    )
    out["forced_generator_changes"] = forced
    return out


def baseline_metrics(
    mesh: TriMesh, field0: NRoSyField, field1: NRoSyField, n: int
) -> dict[str, Any]:
    """The same metrics for the linear baseline ``(1−t) w⁰ + t w¹`` (power form).

    Returns
    -------
    dict
        ``n_singularities`` per frame, ``topology_changes`` (frames whose vertex indices
        equal neither keyframe's), ``index_theorem``, ``zero_faces`` (faces where the
        power form vanished), smoothness numbers and the continuity numbers of
        :func:`temporal_metrics`.
    """
    times = np.arange(n + 1) / n
    ang, mag = linear_baseline(field0, field1, times)
    N = field0.N
    _, i0 = field_indices(mesh, field0)
    _, i1 = field_indices(mesh, field1)
    counts, changes, theorem = [], [], True
    for k in range(n + 1):
        f = NRoSyField(N, ang[k], np.where(mag[k] > 0, mag[k], 0.0))
        _, got = field_indices(mesh, f)
        counts.append(int(np.count_nonzero(got.vertex)))
        theorem &= got.theorem_holds
        if not (np.array_equal(got.vertex, i0.vertex) or np.array_equal(got.vertex, i1.vertex)):
            changes.append(k)
    out: dict[str, Any] = {
        "n_singularities": counts,
        "topology_changes": changes,
        "index_theorem": bool(theorem),
        "zero_faces": int(np.count_nonzero(mag == 0)),
    }
    out.update(_smoothness(N, ang))
    out.update(temporal_metrics(N, ang))
    return out
