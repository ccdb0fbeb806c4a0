r"""DetailInterpolator (§8, eq. 8): the detail function over time.

.. math::

    \min_{\psi_f}\ \tfrac12\sum_k \|\theta^{t_k} - \theta^{t_{k-1}}\|^2
    \quad\text{s.t.}\quad
    \theta^{t_k} = \star_1 d_0\psi_v^{t_k} + H\alpha^{t_k} + d_1^\top\psi_f^{t_k},
    \ \psi_f^{t_0}, \psi_f^{t_n} \text{ prescribed}, \tag{8}

with :math:`\psi_f` constant along each boundary loop's faces and fixed to 0 in one
face per frame (its constant is irrelevant). The paper uses CG; writing
:math:`g_k = \theta_{exact}^k + H\alpha^k = d_1^\top\beta_k + r_k` gives the closed
form :math:`\psi_f^k = \operatorname{lerp}(\beta_0+\psi_f^0, \beta_n+\psi_f^n; t_k) - \beta_k`
(``polarinterp/plugins/detail_interpolator.py``).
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

__all__ = ["DetailInterpolator", "DetailProblem", "DetailSequence"]


@dataclass(frozen=True)
class DetailProblem:
    r"""Input of :meth:`DetailInterpolator.interpolate`.

    Attributes
    ----------
    times : ndarray, shape (n+1,)
    psi_f_start, psi_f_end : ndarray, shape (|F|,)
        The keyframes' detail functions.
    connection : ndarray, shape (n+1, |E|)
        :math:`\theta_{exact}^{t_k} + H\alpha^{t_k}` (no detail part).
    N : int, optional
        Symmetry order; implementations that keep the connection legal
        (:mod:`polarinterp.numerics.legalize`) need it.
    offsets : ndarray, shape (n+1, |F|), optional
        Added to the optimum of (8) in the frames ``1..n−1`` before legalisation: the
        sub-edge positions of travelling singularities
        (:func:`polarinterp.numerics.subedge.detail_offsets`); ``None``: none.
    """

    times: NDArray[np.float64]
    psi_f_start: NDArray[np.float64]
    psi_f_end: NDArray[np.float64]
    connection: NDArray[np.float64]
    N: int | None = None
    offsets: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class DetailSequence:
    """Output of :meth:`DetailInterpolator.interpolate`.

    Attributes
    ----------
    psi_f : ndarray, shape (n+1, |F|)
        Rows 0 and n equal the keyframes' (up to the per-frame constant).
    objective : float
        The objective of (8) at the returned detail functions (with the offsets and the
        legalisation's correction, when there are any).
    status : str
        A :class:`~polarinterp.status.SolveStatus` value.
    iterations : int
        CG iterations (0 for the closed form).
    legalization : dict, optional
        What :func:`polarinterp.numerics.legalize.legalize_detail` changed
        (``LegalizeResult.to_dict()``), when the implementation ran it; with
        ``sub_edge_dropped`` (frames legalised only once their offset was removed,
        :func:`polarinterp.numerics.subedge.legalize_with_offsets`) when there are any.
    """

    psi_f: NDArray[np.float64]
    objective: float
    status: str
    iterations: int = 0
    legalization: dict | None = None


class DetailInterpolator(Stage):
    """Interface: solve (8). Implementations typically set ``backend_kind = "poisson"``."""

    stage: ClassVar[str] = "detail_interpolator"

    @abstractmethod
    def interpolate(self, mesh: TriMesh, problem: DetailProblem) -> DetailSequence:
        """Smoothest-in-time detail function.

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
        problem : DetailProblem

        Returns
        -------
        DetailSequence
        """
