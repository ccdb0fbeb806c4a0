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

Streaming. The runner solves (8) with :meth:`DetailInterpolator.interpolate` when the
segment's frames fit one block; otherwise it calls :meth:`DetailInterpolator.stream` and
takes the detail functions block by block (:class:`DetailStream`), so that no
``(n+1, |F|)`` array needs to exist. The default :meth:`~DetailInterpolator.stream`
solves the whole problem with ``interpolate`` and hands out its rows (correct for every
implementation, but it holds the whole ``psi_f``); an implementation whose frame ``k``
depends only on frames ``0``, ``k`` and ``n`` (the closed form) overrides it. For such
runs ``DetailProblem.connection`` and ``offsets`` are lazy
:class:`~polarinterp.stages.frames.FrameArray` s (``np.asarray`` materialises them).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from polarinterp.stages.base import Stage

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = [
    "DetailInterpolator",
    "DetailProblem",
    "DetailSequence",
    "DetailStream",
    "SequenceStream",
]


@dataclass(frozen=True)
class DetailProblem:
    r"""Input of :meth:`DetailInterpolator.interpolate`.

    Attributes
    ----------
    times : ndarray, shape (n+1,)
    psi_f_start, psi_f_end : ndarray, shape (|F|,)
        The keyframes' detail functions.
    connection : ndarray or FrameArray, shape (n+1, |E|)
        :math:`\theta_{exact}^{t_k} + H\alpha^{t_k}` (no detail part); a lazy
        :class:`~polarinterp.stages.frames.FrameArray` when the runner streams frames.
    N : int, optional
        Symmetry order; implementations that keep the connection legal
        (:mod:`polarinterp.numerics.legalize`) need it.
    offsets : ndarray or FrameArray, shape (n+1, |F|), optional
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
    psi_f : ndarray, shape (n+1, |F|), or None
        Rows 0 and n equal the keyframes' (up to the per-frame constant). ``None`` only
        in the summary :meth:`DetailStream.result` returns (the frames were handed out
        block by block).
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

    psi_f: NDArray[np.float64] | None
    objective: float
    status: str
    iterations: int = 0
    legalization: dict | None = None


class DetailStream(ABC):
    """The solution of (8) handed out frame block by frame block.

    The runner calls :meth:`frames` for consecutive blocks covering frames ``0..n`` in
    order, each once, then :meth:`result`. Returned by :meth:`DetailInterpolator.stream`.
    """

    @abstractmethod
    def frames(self, start: int, stop: int) -> NDArray[np.float64]:
        """Detail functions of frames ``start..stop−1``, shape ``(stop − start, |F|)``.

        Equal (to rounding) to those rows of ``interpolate(mesh, problem).psi_f``.
        """

    @abstractmethod
    def result(self) -> DetailSequence:
        """Objective, status, iterations and legalisation of the whole solution.

        Called once every frame has been handed out; ``psi_f`` is ``None``.
        """


class SequenceStream(DetailStream):
    """A :class:`DetailStream` over a solved :class:`DetailSequence` (the default)."""

    def __init__(self, sequence: DetailSequence) -> None:
        if sequence.psi_f is None:
            raise ValueError("SequenceStream needs a DetailSequence with psi_f")
        self._seq = sequence

    def frames(self, start: int, stop: int) -> NDArray[np.float64]:
        """Rows ``start..stop−1`` of the solution."""
        assert self._seq.psi_f is not None
        return np.asarray(self._seq.psi_f[start:stop], dtype=float)

    def result(self) -> DetailSequence:
        """The solution's summary (``psi_f`` ``None``)."""
        return replace(self._seq, psi_f=None)


class DetailInterpolator(Stage):
    """Interface: solve (8). Implementations typically set ``backend_kind = "poisson"``."""

    stage: ClassVar[str] = "detail_interpolator"

    def stream(self, mesh: TriMesh, problem: DetailProblem) -> DetailStream:
        """Solve (8) for frame-by-frame use (see the module notes).

        The default solves it whole (:meth:`interpolate`) and hands out its rows; an
        implementation that can compute a block of frames without the others overrides
        this so that memory does not grow with ``n``.

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
        problem : DetailProblem

        Returns
        -------
        DetailStream
        """
        return SequenceStream(self.interpolate(mesh, problem))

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
