r"""Preprocessor: a keyframe field → its polar representation (§3.1).

Given an N-RoSy with representative unit vector :math:`u_f` per face (angle
:math:`\varphi_f` in the face basis), principal matching gives the connection
:math:`\theta_e = \operatorname{wrap}(\varphi_R - \varphi_L - \rho_e) \in (-\pi/N, \pi/N]`
on interior edges, and the polar Hodge decomposition

.. math::

    \theta = \star_1 d_0 \psi_v + d_1^\top \psi_f + H\alpha,
    \qquad \Delta_0 \psi_v = d_0^\top\theta,

with the field curvature :math:`K_v = \bar K_v + (d_0^\top\theta)_v` and integer index
numerators :math:`(d_0^\top\theta)_v + \bar K_v = 2\pi I_v/N` (interior vertices),
:math:`\sum_{v\in b}(d_0^\top\theta)_v + \bar K_b = 2\pi I_b/N` (boundary loops),
:math:`(G\theta)_c + \bar K_c = 2\pi I_c/N` (generators). The global rotation
:math:`\theta_0` is the field's angle in one fixed face. Conventions: ``docs/conventions.md``.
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

__all__ = ["KeyframeField", "PolarKeyframe", "Preprocessor"]


@dataclass(frozen=True)
class KeyframeField:
    """One input keyframe as plain arrays.

    Attributes
    ----------
    N : int
        Symmetry order (1 = vector field, 4 = cross field).
    vectors : ndarray, shape (|F|, 3)
        A representative tangent vector per face (its length is ignored;
        see ``magnitudes``). The N-RoSy is its rotations by :math:`2\\pi k/N`.
    magnitudes : ndarray, shape (|F|,), optional
        Per-face magnitude; ``None`` means the lengths of ``vectors``.
    """

    N: int
    vectors: NDArray[np.float64]
    magnitudes: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class PolarKeyframe:
    r"""Polar representation of one keyframe.

    Attributes
    ----------
    N : int
        Symmetry order.
    theta : ndarray, shape (|E|,)
        Principal-matching connection :math:`\theta_e`, 0 on boundary edges.
    psi_v : ndarray, shape (|V|,)
        :math:`\Delta_0 \psi_v = d_0^\top \theta`, mean zero over the non-ear vertices
        (``mesh.ears``, which get 0); its constant matters: it is eq. 6's end frame.
    psi_f : ndarray, shape (|F|,)
        Detail function (constant along each boundary loop's faces).
    alpha : ndarray, shape (2g,)
        Harmonic coefficients.
    theta0 : float
        Global rotation: the field's angle in the anchor face.
    anchor_face : int
        The face ``theta0`` refers to.
    curvature : ndarray, shape (|V|,)
        Field curvature :math:`K_v = \bar K_v + (d_0^\top\theta)_v` at every vertex.
    vertex_indices : ndarray of int64, shape (|V|,)
        :math:`I_v` (index :math:`I_v/N`) at interior vertices, 0 at boundary vertices.
    boundary_indices : ndarray of int64, shape (n_loops,)
        :math:`I_b` per boundary loop (mesh loop order).
    generator_indices : ndarray of int64, shape (2g,)
        :math:`I_c` per generator cycle (mesh generator order).
    magnitudes : ndarray, shape (|F|,)
        Per-face magnitude.
    """

    N: int
    theta: NDArray[np.float64]
    psi_v: NDArray[np.float64]
    psi_f: NDArray[np.float64]
    alpha: NDArray[np.float64]
    theta0: float
    anchor_face: int
    curvature: NDArray[np.float64]
    vertex_indices: NDArray[np.int64]
    boundary_indices: NDArray[np.int64]
    generator_indices: NDArray[np.int64]
    magnitudes: NDArray[np.float64]


class Preprocessor(Stage):
    """Interface: principal matching and polar Hodge decomposition of a keyframe.

    Implementations typically use a ``poisson`` backend (``uses = ("poisson",)``)
    for :math:`\\Delta_0\\psi_v = d_0^\\top\\theta` and the face Laplacian.
    """

    stage: ClassVar[str] = "preprocessor"

    @abstractmethod
    def decompose(self, mesh: TriMesh, field: KeyframeField) -> PolarKeyframe:
        """Polar representation of ``field`` on ``mesh``.

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
        field : KeyframeField

        Returns
        -------
        PolarKeyframe
            Round trip polar → field must reproduce ``field`` to ~1e-10.

        Raises
        ------
        polarinterp.errors.InputError
            Shapes do not match the mesh, or a vector is zero / not tangent.
        """
