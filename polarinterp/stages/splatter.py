r"""Splatter (§6.1–6.2): drag matched indices along geodesics, snapped to vertices.

For every nonzero :math:`T_{ij}` and time :math:`t_k \in (0,1)`, index :math:`T_{ij}`
(curvature :math:`2\pi T_{ij}/N`) is placed at the vertex of the geodesic from
:math:`i` to :math:`j` reached at constant speed at time :math:`t_k`. Then

* between interior vertices: the index is added to :math:`K^{t_k}_v`; if the path
  touches a boundary vertex of loop :math:`b` at :math:`t_k`, it is added to the
  loop's singular budget :math:`r_b^{t_k}` instead;
* between a point and a loop: the path to the loop's nearest vertex is used, and the
  interior part starts (ends) at :math:`t = 1/4` (:math:`3/4`); before (after) that
  the index is in the loop's budget (the timing rule is an option);
* :math:`i = j` a loop: the budget holds :math:`2\pi T_{ii}/N` at every time.

Without boundary :math:`K^{t_k}` is fully prescribed and
:math:`\Delta_0\psi_v^{t_k} = K^{t_k} - \bar K` needs no optimisation (§6.1).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from polarinterp.stages.base import Stage
from polarinterp.stages.matcher import Sites

if TYPE_CHECKING:
    import scipy.sparse as sp

    from polarinterp.mesh import TriMesh

__all__ = ["CurvatureSchedule", "SplatProblem", "Splatter"]


@dataclass(frozen=True)
class SplatProblem:
    """Input of :meth:`Splatter.splat`.

    Attributes
    ----------
    N : int
        Symmetry order.
    times : ndarray, shape (n+1,)
        Increasing, ``times[0] == 0``, ``times[-1] == 1`` (segment-local).
    sources, targets : Sites
        The matched sites of the two keyframes.
    plan : ndarray of int64, shape (len(sources), len(targets))
        The integral matching :math:`T`.
    generator_start, generator_end : ndarray of int64, shape (2g,), optional
        The keyframes' generator index numerators, for splatters that add index to make
        forced generator changes continuous (``docs/continuity.md``).
    """

    N: int
    times: NDArray[np.float64]
    sources: Sites
    targets: Sites
    plan: NDArray[np.int64]
    generator_start: NDArray[np.int64] | None = None
    generator_end: NDArray[np.int64] | None = None


@dataclass(frozen=True)
class CurvatureSchedule:
    r"""Output of :meth:`Splatter.splat`: where the index is at every time.

    Attributes
    ----------
    times : ndarray, shape (n+1,)
    vertex_indices : ndarray of int64, shape (n+1, |V|)
        Prescribed :math:`I_v^{t_k}` at interior vertices (0 at boundary vertices);
        :math:`K_v^{t_k} = 2\pi I_v^{t_k}/N`. Int64 as the stages see it; the runner
        keeps it afterwards in the smallest integer dtype that holds it (int8 mostly).
    boundary_budget : ndarray of int64, shape (n+1, n_loops)
        :math:`I_b^{t_k}` with :math:`r_b^{t_k} = 2\pi I_b^{t_k}/N`.
    paths : tuple of ndarray of int64
        The vertex path of each nonzero plan entry (row-major order; an entry whose
        units travel in lanes, one path per lane), for viewers; then the half-loops of
        any index the splatter added itself (the ``±1`` handle pairs of
        ``generator_changes: pair``, two paths per pair).
    sub_edge : sparse matrix, shape (n+1, |E|), optional
        Where the travelling indices are between vertices: per frame and edge, index
        numerators times the signed fraction of the edge (canonical direction) from a
        unit's snapped vertex to its exact position (``|fraction| ≤ 1/2``). The runner
        turns it into detail offsets that move the field continuously between snaps
        (:func:`polarinterp.numerics.subedge.detail_offsets`); ``None``: snapped only.
    plan_paths : int, optional
        How many of ``paths`` are the plan entries' (the rest: index the splatter added);
        ``None``: one per nonzero plan entry.
    pace : str, optional
        What the travelling units covered at constant speed, if the implementation says
        (``geodesic``: ``"field"``, ``"arc"``, or ``"mixed"`` when its handle pairs went
        by arc length; reported in ``statuses[…].splatter.pace``).
    """

    times: NDArray[np.float64]
    vertex_indices: NDArray[np.int64]
    boundary_budget: NDArray[np.int64]
    paths: tuple[NDArray[np.int64], ...] = ()
    sub_edge: sp.csr_matrix | None = None
    pace: str | None = None
    plan_paths: int | None = None


class Splatter(Stage):
    """Interface: turn a matching into per-frame prescribed indices and loop budgets.

    Implementations set ``backend_kind = "geodesic"`` (they need vertex paths).
    Every frame must satisfy the index theorem
    :math:`\\sum_v I_v^{t_k} + \\sum_b I_b^{t_k} = N\\chi`, and frames 0 and n must
    equal the keyframes' indices.
    """

    stage: ClassVar[str] = "splatter"

    @abstractmethod
    def splat(self, mesh: TriMesh, problem: SplatProblem) -> CurvatureSchedule:
        """Per-frame indices and boundary budgets.

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
        problem : SplatProblem

        Returns
        -------
        CurvatureSchedule
        """
