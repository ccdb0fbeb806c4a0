r"""MagnitudeInterpolator: per-face magnitudes over time (the paper leaves it open).

A typical choice interpolates linearly in log space,
:math:`m_f^{t} = \exp((1-t)\log m_f^0 + t\log m_f^1)`, so unit inputs stay unit.

Times are independent, and the runner relies on it: on a segment that does not fit one
block of frames it calls :meth:`MagnitudeInterpolator.interpolate` once per block, with
``times`` the block's frames' between the segment's ends (``[0, t_k0, …, t_k1−1, 1]``),
and keeps the rows between the first and the last. Row ``j`` of the result must depend
on ``times[j]`` and the keyframes' magnitudes alone; the first and last rows (``t = 0``,
``t = 1``) are the keyframes' (the conformance kit checks both:
:func:`polarinterp.testing.check_magnitude_interpolator`).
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
    times : ndarray, shape (m,)
        Times in ``[0, 1]`` of the frames wanted, increasing, from ``0`` to ``1``: every
        frame of a segment (``k/n``, ``m = n + 1``) or one block of them between the two
        ends.
    start, end : ndarray, shape (|F|,)
        Positive per-face magnitudes of the keyframes (at ``t = 0`` and ``t = 1``).
    """

    times: NDArray[np.float64]
    start: NDArray[np.float64]
    end: NDArray[np.float64]


@dataclass(frozen=True)
class MagnitudeSequence:
    """Output of :meth:`MagnitudeInterpolator.interpolate`.

    Attributes
    ----------
    magnitudes : ndarray, shape (m, |F|), or None
        One row per time; rows 0 and ``m − 1`` (``t = 0`` and ``t = 1``) the keyframes'
        magnitudes. An
        interpolator always returns it; ``None`` only in the summary a streamed run
        keeps (``Segment.stages["magnitude_interpolator"]``: the frames went to the
        output).
    """

    magnitudes: NDArray[np.float64] | None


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
