"""Magnitude interpolators: ``log`` (geometric; unit stays unit) and ``linear``.

Thin adapters over :func:`polarinterp.pipeline.magnitudes.interpolate_magnitudes`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from polarinterp.stages.magnitude_interpolator import (
    MagnitudeInterpolator,
    MagnitudeProblem,
    MagnitudeSequence,
)

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["LinearMagnitudes", "LogMagnitudes", "MagnitudeOptions"]


class MagnitudeOptions(BaseModel):
    """Options of ``log`` and ``linear`` (none)."""

    model_config = ConfigDict(extra="forbid")


def _interp(problem: MagnitudeProblem, method: str) -> MagnitudeSequence:
    from polarinterp.pipeline.magnitudes import interpolate_magnitudes

    out = interpolate_magnitudes(
        np.asarray(problem.start, dtype=float),
        np.asarray(problem.end, dtype=float),
        np.asarray(problem.times, dtype=float),
        method=method,  # type: ignore[arg-type]
    )
    return MagnitudeSequence(magnitudes=np.asarray(out, dtype=float))


class LogMagnitudes(MagnitudeInterpolator):
    """Per face, linearly in log space: ``m^t = (m^0)^{1-t} (m^1)^t``."""

    name: ClassVar[str] = "log"
    Options: ClassVar[type[BaseModel]] = MagnitudeOptions

    def interpolate(self, mesh: TriMesh | None, problem: MagnitudeProblem) -> MagnitudeSequence:
        """Magnitudes per frame (``mesh`` is not used)."""
        return _interp(problem, "log")


class LinearMagnitudes(MagnitudeInterpolator):
    """Per face, linearly: ``m^t = (1-t) m^0 + t m^1``."""

    name: ClassVar[str] = "linear"
    Options: ClassVar[type[BaseModel]] = MagnitudeOptions

    def interpolate(self, mesh: TriMesh | None, problem: MagnitudeProblem) -> MagnitudeSequence:
        """Magnitudes per frame (``mesh`` is not used)."""
        return _interp(problem, "linear")
