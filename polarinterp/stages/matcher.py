r"""Matcher (§5): signed optimal transport between singularities, eq. (4)/(5).

With :math:`q^0, q^1` the nonzero index numerators of the singular points and
boundary loops of the two keyframes (:math:`\sum_i q^0_i = \sum_j q^1_j` by the index
theorem) and :math:`D_{ij}` geodesic distances (to a loop: to its nearest vertex),

.. math::

    \min_T \sum_{ij} D_{ij}^2 |T_{ij}|
    \quad\text{s.t.}\quad \sum_j T_{ij} = q^0_i,\ \ \sum_i T_{ij} = q^1_j. \tag{4}

Splitting :math:`T = R - S`, :math:`R, S \ge 0` gives the LP (5)

.. math::

    \min \sum_{ij} D_{ij}^2 (R_{ij} + S_{ij})
    \ \text{s.t.}\ \sum_j (R_{ij} - S_{ij}) = q^0_i,\ \sum_i (S_{ij} - R_{ij}) = -q^1_j,
    \ R, S \ge 0,

whose constraint matrix is totally unimodular, so an integral optimum exists
(Proposition 5.1). Implementations must return an integral plan and report how far
the raw solution was from integral.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from polarinterp.errors import InputError, TopologyError
from polarinterp.stages.base import Stage

__all__ = ["INTEGRAL_TOL", "Matcher", "Matching", "MatchingProblem", "Sites"]

#: Largest distance of a plan entry from an integer that still counts as integral.
INTEGRAL_TOL = 1e-6


@dataclass(frozen=True)
class Sites:
    """Singular points and boundary loops with a nonzero index (one side of §5).

    Entry ``i`` is a singular vertex (``vertex[i] >= 0``, ``loop[i] == -1``) or a
    boundary loop (``loop[i] >= 0``, ``vertex[i] == -1``).

    Attributes
    ----------
    vertex : ndarray of int64, shape (m,)
    loop : ndarray of int64, shape (m,)
    index : ndarray of int64, shape (m,)
        Index numerators :math:`q_i` (the index is :math:`q_i/N`), nonzero.
    """

    vertex: NDArray[np.int64]
    loop: NDArray[np.int64]
    index: NDArray[np.int64]

    def __post_init__(self) -> None:
        v, lp, q = (np.asarray(a) for a in (self.vertex, self.loop, self.index))
        if not (v.shape == lp.shape == q.shape) or v.ndim != 1:
            raise InputError(
                f"Sites: vertex, loop and index must be 1-D of equal length, got "
                f"{v.shape}, {lp.shape}, {q.shape}"
            )
        bad = np.flatnonzero((v >= 0) == (lp >= 0))
        if bad.size:
            raise InputError(
                f"Sites: entry {int(bad[0])} must be exactly one of a vertex or a loop"
            )

    @property
    def is_loop(self) -> NDArray[np.bool_]:
        """Whether each entry is a boundary loop."""
        return np.asarray(self.loop) >= 0

    def as_list(self) -> list[tuple[str, int]]:
        """The sites as ``[("vertex", v) | ("loop", b)]`` (the geodesic helpers' keys)."""
        return [
            ("loop", int(b)) if b >= 0 else ("vertex", int(v))
            for v, b in zip(np.asarray(self.vertex), np.asarray(self.loop), strict=True)
        ]

    @classmethod
    def from_list(cls, sites: list[tuple[str, int]], index: NDArray[np.int64]) -> Sites:
        """Sites from ``[("vertex", v) | ("loop", b)]`` and their index numerators."""
        return cls(
            vertex=np.array([i if k == "vertex" else -1 for k, i in sites], dtype=np.int64),
            loop=np.array([i if k == "loop" else -1 for k, i in sites], dtype=np.int64),
            index=np.asarray(index, dtype=np.int64).reshape(len(sites)),
        )

    def to_json(self, i: int) -> dict[str, int]:
        """Entry ``i`` as ``{"vertex": v}`` or ``{"loop": b}`` (``singularities.json``)."""
        b = int(np.asarray(self.loop)[i])
        return {"loop": b} if b >= 0 else {"vertex": int(np.asarray(self.vertex)[i])}

    def __len__(self) -> int:
        return int(np.asarray(self.index).shape[0])


@dataclass(frozen=True)
class MatchingProblem:
    r"""Input of :meth:`Matcher.match`.

    Attributes
    ----------
    N : int
        Symmetry order.
    sources : Sites
        :math:`q^0` (keyframe 0).
    targets : Sites
        :math:`q^1` (keyframe 1).
    cost : ndarray, shape (len(sources), len(targets))
        :math:`D_{ij}^2`, built by the pipeline with the run's geodesic backend.
    """

    N: int
    sources: Sites
    targets: Sites
    cost: NDArray[np.float64]

    def validate(self) -> None:
        """Check shapes and the index balance.

        Raises
        ------
        InputError
            ``cost`` has the wrong shape or is negative / not finite.
        TopologyError
            :math:`\\sum q^0 \\ne \\sum q^1` (different N or mesh, corrupted input):
            this is an input error, never reported as an infeasible LP.
        """
        c = np.asarray(self.cost)
        if c.shape != (len(self.sources), len(self.targets)):
            raise InputError(
                f"matching: cost has shape {c.shape}, expected "
                f"({len(self.sources)}, {len(self.targets)})"
            )
        if c.size and (not np.all(np.isfinite(c)) or c.min() < 0):
            raise InputError("matching: cost must be finite and non-negative")
        s0 = int(np.sum(self.sources.index))
        s1 = int(np.sum(self.targets.index))
        if s0 != s1:
            raise TopologyError(
                f"matching: index sums differ ({s0}/{self.N} vs {s1}/{self.N}); the "
                "keyframes cannot be matched (different N or mesh, or corrupted input)"
            )


@dataclass(frozen=True)
class Matching:
    """Output of :meth:`Matcher.match`.

    Attributes
    ----------
    plan : ndarray of int64, shape (len(sources), len(targets))
        :math:`T_{ij}`, integral, with row sums :math:`q^0` and column sums :math:`q^1`.
    objective : float
        :math:`\\sum_{ij} D_{ij}^2 |T_{ij}|`.
    status : str
        A :class:`polarinterp.status.SolveStatus` value.
    solver : str
        The backend (or algorithm) that solved it.
    max_fractionality : float
        :math:`\\max_{ij} |T^{raw}_{ij} - T_{ij}|` of the solver's raw solution.
    """

    plan: NDArray[np.int64]
    objective: float
    status: str
    solver: str
    max_fractionality: float = 0.0


class Matcher(Stage):
    """Interface: solve the signed transport problem (4).

    LP-based implementations set ``backend_kind = "lp"`` (and require ``"milp"``
    when they pass an integrality flag); a min-cost-flow one needs no backend.
    """

    stage: ClassVar[str] = "matcher"

    @abstractmethod
    def match(self, problem: MatchingProblem) -> Matching:
        """Optimal integral plan of (4).

        Parameters
        ----------
        problem : MatchingProblem
            Implementations call ``problem.validate()`` first.

        Returns
        -------
        Matching

        Raises
        ------
        polarinterp.errors.TopologyError
            Unbalanced index sums.
        polarinterp.errors.SolverError
            The solver's status is not optimal.
        """
