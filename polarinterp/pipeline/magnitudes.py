r"""Magnitudes per frame and the linear baseline (Fig. 18).

The paper leaves magnitudes open; here they are interpolated per face linearly in
log space, :math:`\ell^t = (\ell^0)^{1-t} (\ell^1)^t` (``"log"``; unit inputs stay
exactly unit), or linearly (``"linear"``). ``"log"`` falls back to linear on faces
where either magnitude is 0.

The baseline interpolates the power forms :math:`w = \ell e^{iNφ}` linearly,
:math:`w^t = (1-t) w^0 + t w^1`, unaware of topology.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from polarinterp.errors import InputError
from polarinterp.field.nrosy import NRoSyField

__all__ = ["interpolate_magnitudes", "linear_baseline"]


def interpolate_magnitudes(
    m0: np.ndarray,
    m1: np.ndarray,
    times: np.ndarray,
    *,
    method: Literal["log", "linear"] = "log",
) -> np.ndarray:
    """Per-face magnitudes ``(n+1, |F|)`` at ``times`` ``(n+1,)`` in ``[0, 1]``."""
    t = np.asarray(times, dtype=float)[:, None]
    m0 = np.asarray(m0, dtype=float)[None, :]
    m1 = np.asarray(m1, dtype=float)[None, :]
    lin = (1.0 - t) * m0 + t * m1
    if method == "linear":
        return lin
    if method != "log":
        raise InputError(f"unknown magnitude interpolation {method!r} (choose log, linear)")
    pos = (m0 > 0) & (m1 > 0)
    with np.errstate(divide="ignore"):
        lg = np.exp((1.0 - t) * np.log(np.where(pos, m0, 1.0)) + t * np.log(np.where(pos, m1, 1.0)))
    out = np.where(pos, lg, lin)
    same = m0 == m1
    return np.where(same, np.broadcast_to(m0, out.shape), out)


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
