r"""Quality metrics of an interpolated sequence (``docs/run.md``, "What right means").

For every frame:

* the singularities recomputed from the output field by principal matching equal the
  prescribed ones (interior vertices, loops, generators);
* the index theorem :math:`\sum I_v + \sum I_b = Nχ` holds;

and for the sequence:

* frames ``0`` and ``n`` (every keyframe) equal the keyframes up to N-symmetry;
* temporal smoothness: mean and max per-face angle change (mod :math:`2π/N`) between
  consecutive frames.

:func:`baseline_metrics` gives the same numbers for the linear power-form baseline,
which has no prescription: it reports how many singularities each frame has and how
many frames differ from the topology of both keyframes.

Principal matching can only recover prescribed indices when the interpolated
connection satisfies :math:`|θ_e| < π/N` on every edge; the detail interpolators'
legalisation (:mod:`polarinterp.numerics.legalize`) restores it where eq. 6 and 8
break it, and frames where it cannot are reported here as mismatched.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from polarinterp.field import NRoSyField, field_indices
from polarinterp.mesh import TriMesh
from polarinterp.run.baseline import linear_baseline
from polarinterp.run.result import Result

__all__ = ["angle_changes", "baseline_metrics", "evaluate"]


def angle_changes(N: int, angles: np.ndarray) -> np.ndarray:
    """Per-face angle change between consecutive frames mod ``2π/N``, ``(n, |F|)``."""
    d = np.diff(angles, axis=0)
    return np.abs(np.angle(np.exp(1j * N * d))) / N


def _smoothness(N: int, angles: np.ndarray) -> dict[str, Any]:
    ch = angle_changes(N, angles)
    if ch.size == 0:
        return {"mean_angle_change": 0.0, "max_angle_change": 0.0, "per_step_mean": []}
    return {
        "mean_angle_change": float(ch.mean()),
        "max_angle_change": float(ch.max()),
        "per_step_mean": [float(x) for x in ch.mean(axis=1)],
        "per_step_max": [float(x) for x in ch.max(axis=1)],
    }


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
        numbers, and per-frame ``frames`` details.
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
        power form vanished), and smoothness numbers.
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
    return out
