r"""GeneratorSolver (§7, eq. 7): generator indices and harmonic part over time.

With :math:`\theta_{exact}^{t_k} = \star_1 d_0 \psi_v^{t_k}`, period matrix
:math:`P = GH` and generator holonomy :math:`\bar K_c`,

.. math::

    \min_{\alpha, I_c}\ \tfrac12\sum_k \|\theta^{t_k} - \theta^{t_{k-1}}\|^2
    \quad\text{s.t.}\quad
    P\alpha^{t_k} = \tfrac{2\pi I_c^{t_k}}{N} - \bar K_c - G\theta_{exact}^{t_k},\
    \theta^{t_k} = H\alpha^{t_k} + \theta_{exact}^{t_k},\
    I_c^{t_0}, I_c^{t_n} \text{ prescribed}, \tag{7}

an integer program in :math:`I_c \in \mathbb Z^{2g\times(n+1)}`. The paper rounds
greedily (relax, round one variable, fix, repeat); the chain structure in time admits
an exact dynamic program over candidate roundings. Integers that keep the field
continuous follow the singularities' crossings of the cycles
(``GeneratorProblem.crossings``): :math:`I^k - C^k` changes only where the keyframes
force it (``docs/continuity.md``).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from polarinterp.errors import InputError
from polarinterp.stages.base import Stage

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["GeneratorProblem", "GeneratorSequence", "GeneratorSolver"]


@dataclass(frozen=True)
class GeneratorProblem:
    r"""Input of :meth:`GeneratorSolver.solve`.

    Attributes
    ----------
    N : int
        Symmetry order.
    times : ndarray, shape (n+1,)
    theta_exact : ndarray or FrameArray, shape (n+1, |E|)
        :math:`\star_1 d_0 \psi_v^{t_k}`; a lazy
        :class:`~polarinterp.stages.frames.FrameArray` (rows computed on demand,
        ``np.asarray`` materialises it) when the runner streams frames.
    indices_start, indices_end : ndarray of int64, shape (2g,)
        :math:`I_c^{t_0}`, :math:`I_c^{t_n}`.
    crossings : ndarray of int64, shape (n+1, 2g), optional
        Cumulative signed crossings :math:`C^k` of the generator cycles by the
        prescribed singularities (``C^0 = 0``;
        :func:`polarinterp.numerics.crossings.generator_crossings`). A field that
        changes continuously has :math:`I^k - C^k` constant; ``None``: unknown
        (treated as no crossings).
    """

    N: int
    times: NDArray[np.float64]
    theta_exact: NDArray[np.float64]
    indices_start: NDArray[np.int64]
    indices_end: NDArray[np.int64]
    crossings: NDArray[np.int64] | None = None

    def validate(self, mesh: TriMesh) -> None:
        """Check shapes against ``mesh``.

        Raises
        ------
        InputError
            ``theta_exact`` is not ``(n+1, |E|)`` with ``n ≥ 1`` and ``len(times)`` rows,
            an index vector is not ``(2g,)`` integers, or ``crossings`` is not
            ``(n+1, 2g)`` integers with row 0 zero.
        """
        # shapes only: a lazy FrameArray is not materialised
        shape = None if self.theta_exact is None else tuple(np.shape(self.theta_exact))
        if shape is None or len(shape) != 2 or shape[1] != mesh.n_edges or shape[0] < 2:
            raise InputError(
                f"generator_solver: theta_exact must be (n+1, {mesh.n_edges}) with n >= 1, "
                f"got {shape}"
            )
        if np.asarray(self.times).shape != (shape[0],):
            raise InputError(
                f"generator_solver: times has shape {np.asarray(self.times).shape}, "
                f"expected ({shape[0]},)"
            )
        ng = 2 * mesh.genus
        for what, I in (("indices_start", self.indices_start), ("indices_end", self.indices_end)):
            a = np.asarray(I)
            if a.shape != (ng,) or (a.size and not np.issubdtype(a.dtype, np.integer)):
                raise InputError(
                    f"generator_solver: {what} must be {ng} integers (2g), got shape {a.shape}"
                )
        if self.crossings is not None:
            C = np.asarray(self.crossings)
            want = (shape[0], ng)
            if C.shape != want or (C.size and not np.array_equal(C, np.rint(C))):
                raise InputError(
                    f"generator_solver: crossings must be integers of shape {want}, "
                    f"got {C.shape}"
                )
            if C.size and np.any(C[0] != 0):
                raise InputError(
                    "generator_solver: crossings must be 0 at frame 0 (they are cumulative)"
                )


@dataclass(frozen=True)
class GeneratorSequence:
    r"""Output of :meth:`GeneratorSolver.solve`.

    Attributes
    ----------
    alpha : ndarray, shape (n+1, 2g)
        Harmonic coefficients :math:`\alpha^{t_k}`.
    indices : ndarray of int64, shape (n+1, 2g)
        :math:`I_c^{t_k}`; rows 0 and n equal the prescribed ends.
    objective : float
        The objective of (7) at the returned integers.
    relaxed_objective : float
        The objective of the continuous relaxation (NaN when not reported); a lower
        bound of ``objective``.
    status : str
        ``"optimal"`` when the integers are a proven optimum of (7), else
        ``"feasible"`` (the default: any integers with the prescribed ends are feasible,
        so a result that does not prove optimality says so; see
        :class:`~polarinterp.status.SolveStatus`).
    """

    alpha: NDArray[np.float64]
    indices: NDArray[np.int64]
    objective: float
    relaxed_objective: float = float("nan")
    status: str = "feasible"


class GeneratorSolver(Stage):
    """Interface: solve (7) (genus 0: return empty ``(n+1, 0)`` arrays).

    An implementation without an optimality guarantee (e.g. greedy rounding) declares the
    ``"heuristic"`` capability and reports ``status="feasible"`` unless it proves a given
    answer optimal (e.g. ``objective == relaxed_objective``).
    """

    stage: ClassVar[str] = "generator_solver"

    @property
    def solves_eq7(self) -> bool:
        """Whether :meth:`solve` answers eq. 7's integer program itself (the kit then checks
        its optimum unless the implementation is ``heuristic``). ``False`` for a rule that
        restricts the integers further (the built-ins' ``changes: once``, which keeps them
        consistent with the singularities' crossings)."""
        return getattr(self.options, "changes", "free") == "free"

    @abstractmethod
    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices and harmonic coefficients per frame.

        Parameters
        ----------
        mesh : polarinterp.mesh.TriMesh
            Provides :math:`H`, :math:`G`, :math:`P` and :math:`\\bar K_c`.
        problem : GeneratorProblem

        Returns
        -------
        GeneratorSequence
        """
