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

from collections.abc import Sequence
from typing import Any

import numpy as np

from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.run.baseline import linear_baseline
from polarinterp.run.frame_metrics import (
    BaselineMetrics,
    FrameMetrics,
    StepStats,
    angle_changes,
    spike_ratio,
)
from polarinterp.run.result import Result

__all__ = [
    "SPIKE_WARNING",
    "BaselineMetrics",
    "FrameMetrics",
    "StepStats",
    "angle_changes",
    "baseline_metrics",
    "evaluate",
    "forced_change_note",
    "mismatch_warning",
    "spike_ratio",
    "spike_warning",
    "temporal_metrics",
]

#: Spike ratio above which a run warns (``report.json`` ``warnings``, ``polarinterp run``).
SPIKE_WARNING = 3.0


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
    stats = StepStats(N)
    stats.add(ang)
    kf = [0, n] if key_frames is None else [int(k) for k in key_frames]
    return stats.temporal([ang[k] for k in kf], excluded_steps=excluded_steps)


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


def mismatch_warning(metrics: dict[str, Any], legalize: bool | None = None) -> str | None:
    """One sentence when some frames show other singularities than the schedule's.

    ``metrics["mismatched_frames"]`` are the frames whose principal matching differs
    from the prescribed indices. ``legalize`` is the detail interpolator's option of
    that name (``False`` adds the hint that legalisation keeps them; ``None``: unknown).
    ``None`` when every frame matches.
    """
    bad = [int(k) for k in metrics.get("mismatched_frames") or []]
    if not bad:
        return None
    runs: list[list[int]] = []
    for k in bad:
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    spans = ", ".join(str(r[0]) if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in runs[:6])
    more = ", …" if len(runs) > 6 else ""
    hint = (
        "; the detail interpolator's legalisation (legalize: true, the default) keeps them"
        if legalize is False
        else ""
    )
    total = metrics.get("frames")
    of = f" of {len(total)}" if isinstance(total, list) else ""
    return (
        f"{len(bad)}{of} frames ({spans}{more}) show other singularities than prescribed "
        f"(metrics.mismatched_frames){hint}"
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
        ``forced_generator_changes``, and per-frame ``frames`` details. The runner
        computes the same with a :class:`FrameMetrics` while it streams the frames.
    """
    m = FrameMetrics(result.mesh, result.N, result.times, result.keyframe_frames,
                     result.keyframes)  # fmt: skip
    for i, seg in enumerate(result.segments):
        m.prescribe(seg.first, seg.vertex_indices, seg.boundary_indices, seg.generator_indices)
        k0 = seg.first + (1 if i else 0)
        for a, b in _blocks(k0, seg.last + 1):
            m.put(a, result.frame_angles(a, b), result.frame_magnitudes(a, b))
    rep = max((s.reproduction_error for s in result.segments), default=0.0)
    return m.result(rep, result.forced_generator_changes)


def _blocks(k0: int, k1: int, size: int = 64) -> list[tuple[int, int]]:
    return [(a, min(k1, a + size)) for a in range(k0, k1, size)]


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
        :func:`temporal_metrics`. Frame by frame (:class:`BaselineMetrics`): memory does
        not grow with ``n·|F|``.
    """
    times = np.arange(n + 1) / n
    m = BaselineMetrics(mesh, field0, field1)
    powers = (field0.power(), field1.power())
    for a, b in _blocks(0, n + 1):
        ang, mag = linear_baseline(field0, field1, times[a:b], powers=powers)
        m.put(a, ang, mag)
    return m.result()
