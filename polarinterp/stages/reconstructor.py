r"""Reconstructor (§9): a unit vector per face from the interpolated connection.

Per frame, with one face fixed, minimise

.. math::

    \sum_{e=(f,g)} \left| v_f\, e^{i(\theta_e+\rho_e)} - v_g \right|^2

over unit complex :math:`v` (face bases; the power form for N > 1), whose minimum is 0
because the interpolant is a polar Hodge decomposition (the paper's per-frame least
squares). Equivalently integrate :math:`\theta + \rho` along a fixed dual spanning
tree in O(|F|). The detail part is applied as a phase:
adding :math:`d_1^\top\psi_f` multiplies face :math:`f`'s vector by
:math:`e^{-i\psi_f(f)}`. The global rotation is left to the Synchronizer.

Frames are independent, and the runner relies on it: on a segment that does not fit one
block of frames it calls :meth:`Reconstructor.reconstruct` once per block, with the
connection and detail functions of frames ``k0..k1−1`` only (a
:class:`ReconstructionProblem` of ``k1 − k0`` rows). An implementation must return for
every frame what it returns for that frame in a call with all frames (the conformance
kit checks it: :func:`polarinterp.testing.check_reconstructor`).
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

__all__ = ["FrameVectors", "ReconstructionProblem", "Reconstructor"]


@dataclass(frozen=True)
class ReconstructionProblem:
    r"""Input of :meth:`Reconstructor.reconstruct`.

    Attributes
    ----------
    N : int
        Symmetry order.
    connection : ndarray, shape (m, |E|)
        :math:`\theta_{exact}^{t_k} + H\alpha^{t_k}` (no detail part) of ``m`` frames:
        every frame of a segment (``m = n + 1``) or one block of them.
    psi_f : ndarray, shape (m, |F|)
        Detail function per frame.
    anchor_face : int
        The face whose representative has angle 0 in every frame.
    """

    N: int
    connection: NDArray[np.float64]
    psi_f: NDArray[np.float64]
    anchor_face: int = 0


@dataclass(frozen=True)
class FrameVectors:
    """Output of :meth:`Reconstructor.reconstruct`.

    Attributes
    ----------
    vectors : ndarray of complex128, shape (m, |F|), or None
        Unit representative per face in the face basis, up to a global rotation per
        frame (angle 0 at ``anchor_face`` before the detail phase); modulus 1 to
        rounding (the runner forms the power forms as ``vectors**N``, and from the
        angles when a block's first frame is not of modulus 1). A reconstructor
        always returns it; ``None`` only in the summary a streamed run keeps
        (``Segment.stages["reconstructor"]``: the frames went to the output).
    residual : ndarray, shape (m,)
        Per-frame least-squares energy (0 up to rounding for an exact interpolant).
    """

    vectors: NDArray[np.complex128] | None
    residual: NDArray[np.float64]


class Reconstructor(Stage):
    """Interface: per-frame field from connection and detail function."""

    stage: ClassVar[str] = "reconstructor"

    @abstractmethod
    def reconstruct(self, mesh: TriMesh, problem: ReconstructionProblem) -> FrameVectors:
        """Unit representatives per face and frame.

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
        problem : ReconstructionProblem

        Returns
        -------
        FrameVectors
        """
