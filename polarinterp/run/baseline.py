r"""The Fig. 18 baseline: linear interpolation of the power forms, unaware of topology.

:math:`w^t = (1-t) w^0 + t w^1` with :math:`w = \ell e^{iNφ}` per face. It is what
``pipeline: linear`` runs and what every run's report compares against
(:func:`polarinterp.run.metrics.baseline_metrics`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField
from polarinterp.field.frame_indices import compact_indices, frame_indices
from polarinterp.mesh import TriMesh
from polarinterp.run.result import Segment
from polarinterp.run.timing import Clock

__all__ = ["linear_baseline", "linear_segment"]


def linear_baseline(
    field0: NRoSyField,
    field1: NRoSyField,
    times: np.ndarray,
    *,
    powers: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Angles and magnitudes ``(n+1, |F|)`` of ``(1−t) w⁰ + t w¹`` on the power form.

    Faces where the interpolated power form vanishes get angle 0 and magnitude 0.
    ``powers``: ``(field0.power(), field1.power())`` when the caller has them (a
    segment's frames are made block by block from the same two).
    """
    if field0.N != field1.N:
        raise InputError(f"keyframes have different N ({field0.N} and {field1.N})")
    w0, w1 = powers if powers is not None else (field0.power(), field1.power())
    t = np.asarray(times, dtype=float)[:, None]
    w = np.multiply(1.0 - t, w0[None, :])
    w += t * w1[None, :]
    ang = np.angle(w)
    ang /= field0.N
    return ang, np.abs(w)


def linear_segment(
    mesh: TriMesh,
    f0: NRoSyField,
    f1: NRoSyField,
    n: int,
    first: int,
    *,
    sinks: Sequence[Any] | None = None,
    block: int | None = None,
    clock: Any = None,
) -> Segment:
    """The Fig. 18 baseline on one segment; indices are recomputed (nothing is prescribed).

    Without ``sinks`` the segment holds its frames (``angles``, ``magnitudes``
    ``(n+1, |F|)``). With ``sinks`` (the runner) the frames are computed ``block`` at a
    time and handed to each sink (with global frame numbers; a segment after the first
    skips its frame 0, the previous one's last) and the segment's ``angles`` and
    ``magnitudes`` are left ``None`` for the runner to fill; only the recomputed indices
    ``(n+1, |V|)`` are kept.
    """
    times = np.arange(n + 1) / n
    block = n + 1 if block is None else max(1, int(block))
    keep = sinks is None
    ang_all = np.empty((n + 1, mesh.n_faces)) if keep else None
    mag_all = np.empty((n + 1, mesh.n_faces)) if keep else None
    vi, bi, gi = [], [], []
    zero = 0
    clock = clock or Clock()
    powers = (f0.power(), f1.power())
    for k0 in range(0, n + 1, block):
        k1 = min(n + 1, k0 + block)
        with clock("runner.linear"):
            ang, mag = linear_baseline(f0, f1, times[k0:k1], powers=powers)
            if k0 == 0:
                ang[0], mag[0] = f0.angles, f0.magnitudes
            if k1 == n + 1:
                ang[-1], mag[-1] = f1.angles, f1.magnitudes
            zero += int(np.count_nonzero(mag == 0))
            if not np.isfinite(ang).all():
                for j in range(k1 - k0):
                    NRoSyField.unit(f0.N, ang[j])  # raises, naming the face
            idx = frame_indices(mesh, f0.N, ang, first=first + k0)
            vi.extend(idx.vertex)
            bi.extend(idx.boundary)
            gi.extend(idx.generator)
        if keep:
            assert ang_all is not None and mag_all is not None
            ang_all[k0:k1], mag_all[k0:k1] = ang, mag
            continue
        assert sinks is not None
        skip = 1 if (first > 0 and k0 == 0) else 0
        for sink in sinks:
            if hasattr(sink, "prescribe"):  # nothing prescribed: the recomputed indices
                sink.prescribe(
                    first + k0,
                    np.asarray(vi[k0:], dtype=np.int64),
                    np.asarray(bi[k0:], dtype=np.int64).reshape(k1 - k0, -1),
                    np.asarray(gi[k0:], dtype=np.int64).reshape(k1 - k0, -1),
                )
            with clock(sink.label):
                sink.put(first + k0 + skip, ang[skip:], mag[skip:])
    return Segment(
        first=first,
        last=first + n,
        angles=ang_all,
        magnitudes=mag_all,
        vertex_indices=compact_indices(np.asarray(vi).reshape(n + 1, mesh.n_vertices)),
        boundary_indices=np.asarray(bi, dtype=np.int64).reshape(n + 1, mesh.n_boundary_loops),
        generator_indices=np.asarray(gi, dtype=np.int64).reshape(n + 1, 2 * mesh.genus),
        statuses={"linear": {"zero_faces": zero}},
    )
