r"""The Fig. 18 baseline: linear interpolation of the power forms, unaware of topology.

:math:`w^t = (1-t) w^0 + t w^1` with :math:`w = \ell e^{iNφ}` per face. It is what
``pipeline: linear`` runs and what every run's report compares against
(:func:`polarinterp.run.metrics.baseline_metrics`).
"""

from __future__ import annotations

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field import NRoSyField, field_indices
from polarinterp.mesh import TriMesh
from polarinterp.run.result import Segment

__all__ = ["linear_baseline", "linear_segment"]


def linear_baseline(
    field0: NRoSyField, field1: NRoSyField, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Angles and magnitudes ``(n+1, |F|)`` of ``(1−t) w⁰ + t w¹`` on the power form.

    Faces where the interpolated power form vanishes get angle 0 and magnitude 0.
    """
    if field0.N != field1.N:
        raise InputError(f"keyframes have different N ({field0.N} and {field1.N})")
    t = np.asarray(times, dtype=float)[:, None]
    w = (1.0 - t) * field0.power()[None, :] + t * field1.power()[None, :]
    return np.angle(w) / field0.N, np.abs(w)


def linear_segment(mesh: TriMesh, f0: NRoSyField, f1: NRoSyField, n: int, first: int) -> Segment:
    """The Fig. 18 baseline on one segment; indices are recomputed (nothing is prescribed)."""
    times = np.arange(n + 1) / n
    ang, mag = linear_baseline(f0, f1, times)
    ang[0], ang[n], mag[0], mag[n] = f0.angles, f1.angles, f0.magnitudes, f1.magnitudes
    vi, bi, gi = [], [], []
    for k in range(n + 1):
        _, idx = field_indices(mesh, NRoSyField(f0.N, ang[k], np.ones(mesh.n_faces)))
        vi.append(idx.vertex)
        bi.append(idx.boundary)
        gi.append(idx.generator)
    return Segment(
        first=first,
        last=first + n,
        angles=ang,
        magnitudes=mag,
        vertex_indices=np.asarray(vi, dtype=np.int64).reshape(n + 1, mesh.n_vertices),
        boundary_indices=np.asarray(bi, dtype=np.int64).reshape(n + 1, mesh.n_boundary_loops),
        generator_indices=np.asarray(gi, dtype=np.int64).reshape(n + 1, 2 * mesh.genus),
        statuses={"linear": {"zero_faces": int(np.count_nonzero(mag == 0))}},
    )
