r"""Magnitude interpolators: ``log`` (geometric; unit stays unit) and ``linear``.

The paper leaves magnitudes open. ``log`` interpolates per face linearly in log space,
:math:`\ell^t = (\ell^0)^{1-t} (\ell^1)^t` (unit inputs stay exactly unit), falling back
to linear on faces where either magnitude is 0; ``linear`` is :math:`(1-t)\ell^0 + t\ell^1`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from polarinterp.stages.magnitude_interpolator import (
    MagnitudeInterpolator,
    MagnitudeProblem,
    MagnitudeSequence,
)

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["LinearMagnitudeInterpolator", "LogMagnitudeInterpolator"]


def _inputs(problem: MagnitudeProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(problem.times, dtype=float)[:, None]
    m0 = np.asarray(problem.start, dtype=float)[None, :]
    m1 = np.asarray(problem.end, dtype=float)[None, :]
    return t, m0, m1


class LogMagnitudeInterpolator(MagnitudeInterpolator):
    """Per face, linearly in log space: ``m^t = (m^0)^{1-t} (m^1)^t``."""

    name: ClassVar[str] = "log"

    def interpolate(self, mesh: TriMesh | None, problem: MagnitudeProblem) -> MagnitudeSequence:
        """Magnitudes per frame (``mesh`` is not used)."""
        t, m0, m1 = _inputs(problem)
        out = np.repeat(m0, t.shape[0], axis=0)  # faces whose magnitude does not change
        moving = np.flatnonzero(m0[0] != m1[0])  # (unit fields: none)
        if moving.size:
            a, b = m0[:, moving], m1[:, moving]
            lin = (1.0 - t) * a + t * b
            pos = (a > 0) & (b > 0)
            with np.errstate(divide="ignore"):
                lg = np.exp(
                    (1.0 - t) * np.log(np.where(pos, a, 1.0)) + t * np.log(np.where(pos, b, 1.0))
                )
            out[:, moving] = np.where(pos, lg, lin)
        return MagnitudeSequence(magnitudes=out)


class LinearMagnitudeInterpolator(MagnitudeInterpolator):
    """Per face, linearly: ``m^t = (1-t) m^0 + t m^1``."""

    name: ClassVar[str] = "linear"

    def interpolate(self, mesh: TriMesh | None, problem: MagnitudeProblem) -> MagnitudeSequence:
        """Magnitudes per frame (``mesh`` is not used)."""
        t, m0, m1 = _inputs(problem)
        return MagnitudeSequence(magnitudes=(1.0 - t) * m0 + t * m1)
