"""The files of ``polarinterp run`` (the output contract, ``docs/run.md``).

``write_outputs(res, directory)`` writes into an existing (temporary) directory:

* ``field.npz`` — ``V`` (|V|,3) float64, ``F`` (|F|,3) int64, ``N`` int64,
  ``times`` (n+1,) float64, ``vectors`` (n+1,|F|,3) float64 (a unit representative
  tangent vector per face and frame; the N-RoSy is its rotations by 2πk/N about the
  face normal) and ``magnitudes`` (n+1,|F|) float64;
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

Use it inside :func:`polarinterp.io.atomic.atomic_output_dir` so a failed run leaves
no half-written output directory.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.field import NRoSyField
from polarinterp.run.progress import NullProgress, Progress
from polarinterp.run.report import build_report, jsonable
from polarinterp.run.result import Result

__all__ = ["baseline_arrays", "field_arrays", "singularities_dict", "write_outputs"]


def field_arrays(res: Result, progress: Progress | None = None) -> dict[str, np.ndarray]:
    """The arrays of ``field.npz`` (``progress`` sees every frame)."""
    progress = progress or NullProgress()
    mesh = res.mesh
    vectors = np.empty((res.n_frames, mesh.n_faces, 3))
    for k in range(res.n_frames):
        progress.frame("field.npz", k, res.n_frames)
        vectors[k] = NRoSyField.unit(res.N, res.angles[k]).vectors(mesh)
    progress.frame("field.npz", res.n_frames, res.n_frames)
    return {
        "V": np.asarray(mesh.V, dtype=np.float64),
        "F": np.asarray(mesh.F, dtype=np.int64),
        "N": np.asarray(res.N, dtype=np.int64),
        "times": np.asarray(res.times, dtype=np.float64),
        "vectors": vectors,
        "magnitudes": np.asarray(res.magnitudes, dtype=np.float64),
    }


def baseline_arrays(res: Result) -> dict[str, np.ndarray]:
    """The arrays of ``baseline.npz``: the linear baseline, laid out as ``field.npz``."""
    from polarinterp.run.baseline import linear_baseline

    mesh = res.mesh
    angles = np.empty((res.n_frames, mesh.n_faces))
    mags = np.empty((res.n_frames, mesh.n_faces))
    for s, seg in enumerate(res.segments):
        n = seg.last - seg.first
        a, m = linear_baseline(res.keyframes[s], res.keyframes[s + 1], np.arange(n + 1) / n)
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


def _dump(path: Path, data: Any) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(jsonable(data), fh, indent=2, allow_nan=False)
        fh.write("\n")


def write_outputs(
    res: Result,
    directory: str | Path,
    *,
    rawfield: bool = False,
    baseline_frames: bool | None = None,
    progress: Progress | None = None,
) -> list[Path]:
    """Write every output file of a run into ``directory`` (which must exist).

    Parameters
    ----------
    res : Result
    directory : str or Path
    rawfield : bool
        Also write ``frames/frame_NNNN.rawfield``.
    baseline_frames : bool, optional
        Also write ``baseline.npz`` (default: the config's ``output.baseline_frames``).
    progress : Progress, optional

    Returns
    -------
    list of Path
        The files written.
    """
    from polarinterp.io.rawfield import write_rawfield

    progress = progress or NullProgress()
    out = Path(directory)
    written = [out / "field.npz", out / "singularities.json", out / "report.json"]
    np.savez_compressed(written[0], **field_arrays(res, progress))  # type: ignore[arg-type]
    _dump(written[1], singularities_dict(res))
    _dump(written[2], build_report(res))
    if baseline_frames is None:
        baseline_frames = bool(getattr(res.resolved.output, "baseline_frames", False))
    if baseline_frames:
        written.append(out / "baseline.npz")
        np.savez_compressed(written[-1], **baseline_arrays(res))  # type: ignore[arg-type]
    if rawfield:
        frames = out / "frames"
        frames.mkdir()
        for k in range(res.n_frames):
            progress.frame("writing", k, res.n_frames)
            mags = np.where(res.magnitudes[k] > 0, res.magnitudes[k], 1.0)
            f = NRoSyField(res.N, res.angles[k], mags)
            path = frames / f"frame_{k:04d}.rawfield"
            write_rawfield(path, f.all_vectors(res.mesh))
            written.append(path)
        progress.frame("writing", res.n_frames, res.n_frames)
    return written
