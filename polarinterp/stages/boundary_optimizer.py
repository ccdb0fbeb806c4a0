r"""BoundaryOptimizer (§6.2, eq. 6): distribute loop budgets over boundary vertices.

.. math::

    \min_{K,\psi_v}\ \tfrac12 \sum_k \|\psi_v^{t_k} - \psi_v^{t_{k-1}}\|_2^2
    \quad\text{s.t.}\quad
    \begin{cases}
    \Delta_0 \psi_v^{t_k} = K^{t_k} - \bar K & \forall k \\
    K^{t_0}, K^{t_n} \text{ prescribed (the keyframes)} \\
    K_v^{t_k} \text{ prescribed } \forall v \notin B \\
    \sum_{v\in b} K_v^{t_k} = r_b^{t_k} & \forall b, k.
    \end{cases} \tag{6}

Eliminating :math:`\psi_v = \Delta_0^+(K - \bar K)` leaves one unknown per boundary
vertex and frame. The paper solves it by linearly-constrained CG (Appendix A); it
also decouples in time by a discrete sine transform. Without boundary
:math:`K` is fully prescribed and each frame is one Poisson solve.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from polarinterp.stages.base import Stage
from polarinterp.stages.splatter import CurvatureSchedule

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["BoundaryOptimizer", "BoundaryProblem", "PotentialSequence"]


@dataclass(frozen=True)
class BoundaryProblem:
    """Input of :meth:`BoundaryOptimizer.optimize`.

    Attributes
    ----------
    N : int
        Symmetry order.
    schedule : CurvatureSchedule
        Interior indices and loop budgets per frame (from the Splatter). With its
        ``sub_edge`` flow the built-in optimizers choose the boundary curvature for the
        exact (unsnapped) positions of travelling indices (``docs/continuity.md``).
    curvature_start, curvature_end : ndarray, shape (|V|,)
        :math:`K^{t_0}`, :math:`K^{t_n}` of the keyframes at every vertex.
    psi_start, psi_end : ndarray, shape (|V|,), optional
        The keyframes' ``ψ_v`` (the preprocessor's), when known; otherwise an
        implementation recovers them as ``Δ0⁺(K − K̄)``.
    """

    N: int
    schedule: CurvatureSchedule
    curvature_start: NDArray[np.float64]
    curvature_end: NDArray[np.float64]
    psi_start: NDArray[np.float64] | None = None
    psi_end: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class PotentialSequence:
    r"""Output of :meth:`BoundaryOptimizer.optimize`.

    Attributes
    ----------
    psi_v : ndarray, shape (n+1, |V|)
        :math:`\psi_v^{t_k}` (mean zero per frame).
    curvature : ndarray, shape (n+1, |V|)
        :math:`K^{t_k}` with the boundary distribution found.
    objective : float
        :math:`\tfrac12\sum_k\|\psi_v^{t_k}-\psi_v^{t_{k-1}}\|^2` — of the potentials
        of the exact positions when the schedule records them (the quantity minimised).
    status : str
        A :class:`~polarinterp.status.SolveStatus` value.
    iterations : int
        Iterations (0 for direct methods).
    residual : float
        Largest violation of the constraints of (6) (0 when not reported).
    """

    psi_v: NDArray[np.float64]
    curvature: NDArray[np.float64]
    objective: float
    status: str
    iterations: int = 0
    residual: float = 0.0


class BoundaryOptimizer(Stage):
    """Interface: solve (6). Implementations typically set ``backend_kind = "poisson"``."""

    stage: ClassVar[str] = "boundary_optimizer"

    @abstractmethod
    def optimize(self, mesh: TriMesh, problem: BoundaryProblem) -> PotentialSequence:
        """Smoothest-in-time :math:`\\psi_v` honouring every prescription of (6).

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
        problem : BoundaryProblem

        Returns
        -------
        PotentialSequence
        """
