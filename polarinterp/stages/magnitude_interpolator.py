r"""MagnitudeInterpolator: per-face magnitudes over time (the paper leaves it open).

A typical choice interpolates linearly in log space,
:math:`m_f^{t} = \exp((1-t)\log m_f^0 + t\log m_f^1)`, so unit inputs stay unit.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from polarinterp.stages.base import Stage

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["MagnitudeInterpolator", "MagnitudeProblem", "MagnitudeSequence"]


@dataclass(frozen=True)
class MagnitudeProblem:
    """Input of :meth:`MagnitudeInterpolator.interpolate`.

    Attributes
    ----------
    times : ndarray, shape (n+1,)
    start, end : ndarray, shape (|F|,)
        Positive per-face magnitudes of the keyframes.
    """

    times: NDArray[np.float64]
    start: NDArray[np.float64]
    end: NDArray[np.float64]


@dataclass(frozen=True)
class MagnitudeSequence:
    """Output: ``magnitudes`` of shape (n+1, |F|); rows 0 and n equal the inputs."""

    magnitudes: NDArray[np.float64]


class MagnitudeInterpolator(Stage):
    """Interface: interpolate per-face magnitudes."""

    stage: ClassVar[str] = "magnitude_interpolator"

    @abstractmethod
    def interpolate(self, mesh: TriMesh, problem: MagnitudeProblem) -> MagnitudeSequence:
        """Magnitudes per frame.

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
        problem : MagnitudeProblem

        Returns
        -------
        MagnitudeSequence
        """
