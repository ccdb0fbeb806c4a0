r"""Linear programs and mixed-integer linear programs.

The problem
-----------
.. math::

    \min_{x\in\mathbb{R}^n} \; c^\top x \quad\text{s.t.}\quad
    A_{eq} x = b_{eq},\;\; A_{ub} x \le b_{ub},\;\; \ell \le x \le u,\;\;
    x_j \in \mathbb{Z} \text{ for } j \text{ with } \mathrm{integrality}_j,

with :math:`c \in \mathbb{R}^n`, :math:`A_{eq} \in \mathbb{R}^{m_{eq}\times n}`,
:math:`A_{ub} \in \mathbb{R}^{m_{ub}\times n}` (dense or scipy.sparse), bounds
:math:`\ell, u` (scalars or shape ``(n,)``, :math:`\pm\infty` allowed; default
:math:`\ell = 0`, :math:`u = +\infty` as in ``scipy.optimize.linprog``).

Integrality constraints are accepted only by backends with the ``"milp"``
capability; any other backend raises :class:`~polarinterp.errors.PluginError`.

A backend implements :meth:`LinearProgram._solve` only: it receives a validated
:class:`LPProblem` (float64 arrays, CSR matrices, explicit bounds) and returns an
:class:`LPResult` whose ``status`` is mapped to :class:`~polarinterp.status.SolveStatus`
(``time`` is filled in by the caller). :meth:`LinearProgram.solve` and
:meth:`LinearProgram.solve_problem` are the public entry points; the latter refuses
integrality without ``"milp"`` and turns a limit status (``iteration_limit``,
``time_limit``) whose point satisfies every constraint (:meth:`LPProblem.violation`
``<=`` :data:`FEASIBILITY_TOL`, integrality included) into ``feasible``.

:func:`signed_transport_lp` builds the paper's signed optimal-transport matching
(§5, eq. 4/5), used by the Matcher stage.
"""

from __future__ import annotations

import dataclasses
import time
from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import scipy.sparse as sp

from polarinterp.backend_kinds.base import Backend, third_party_errors
from polarinterp.errors import InputError, PluginError
from polarinterp.status import SolveStatus
from polarinterp.usage import note

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "FEASIBILITY_TOL",
    "LPProblem",
    "LPResult",
    "LinearProgram",
    "signed_transport_lp",
    "transport_constraints",
]

#: Largest relative constraint violation (:meth:`LPProblem.violation`) of a point that
#: counts as feasible.
FEASIBILITY_TOL = 1e-6


@dataclass(frozen=True)
class LPProblem:
    """A validated (MI)LP in the form above; arrays are float64, matrices CSR.

    Attributes
    ----------
    c : ndarray, shape (n,)
    A_ub : csr_matrix, shape (m_ub, n)
    b_ub : ndarray, shape (m_ub,)
    A_eq : csr_matrix, shape (m_eq, n)
    b_eq : ndarray, shape (m_eq,)
    lb, ub : ndarray, shape (n,)
        Bounds, :math:`\\pm\\infty` allowed.
    integrality : ndarray of bool, shape (n,) or None
        ``True`` where :math:`x_j` must be an integer.
    """

    c: NDArray[np.float64]
    A_ub: sp.csr_matrix
    b_ub: NDArray[np.float64]
    A_eq: sp.csr_matrix
    b_eq: NDArray[np.float64]
    lb: NDArray[np.float64]
    ub: NDArray[np.float64]
    integrality: NDArray[np.bool_] | None

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.c.size)

    @property
    def is_mip(self) -> bool:
        """Whether any variable is integral."""
        return self.integrality is not None and bool(self.integrality.any())

    def violation(self, x: ArrayLike) -> float:
        """Largest relative violation of any constraint (bounds and integrality too) at ``x``.

        Each row's violation is divided by ``1 + |b|`` (bounds by ``1 + |bound|``);
        integrality counts the distance to the nearest integer.

        Parameters
        ----------
        x : array_like, shape (n,)

        Returns
        -------
        float
            ``0`` for a feasible point; ``inf`` for a wrong shape or non-finite entries.
        """
        xv = np.asarray(x, dtype=np.float64).ravel()
        if xv.shape != (self.n,) or not np.all(np.isfinite(xv)):
            return float("inf")
        parts = [0.0]
        if self.b_eq.size:
            eq = np.abs(self.A_eq @ xv - self.b_eq) / (1 + np.abs(self.b_eq))
            parts.append(float(eq.max()))
        if self.b_ub.size:
            over = np.maximum(self.A_ub @ xv - self.b_ub, 0.0)
            parts.append(float(np.max(over / (1 + np.abs(self.b_ub)))))
        for bound, gap in ((self.lb, self.lb - xv), (self.ub, xv - self.ub)):
            finite = np.isfinite(bound)
            if finite.any():
                rel = np.maximum(gap[finite], 0.0) / (1 + np.abs(bound[finite]))
                parts.append(float(rel.max()))
        if self.is_mip:
            xi = xv[self.integrality]  # type: ignore[index]
            parts.append(float(np.max(np.abs(xi - np.rint(xi)), initial=0.0)))
        return max(parts)

    @classmethod
    def build(
        cls,
        c: ArrayLike,
        *,
        A_ub: ArrayLike | sp.spmatrix | None = None,
        b_ub: ArrayLike | None = None,
        A_eq: ArrayLike | sp.spmatrix | None = None,
        b_eq: ArrayLike | None = None,
        lb: ArrayLike = 0.0,
        ub: ArrayLike = np.inf,
        integrality: ArrayLike | None = None,
    ) -> LPProblem:
        """Validate and normalise; raises :class:`InputError` naming the bad argument."""
        cv = np.asarray(c, dtype=np.float64).ravel()
        n = cv.size
        if not np.all(np.isfinite(cv)):
            raise InputError("LP: c has non-finite entries")

        def mat(A: object, b: object, what: str) -> tuple[sp.csr_matrix, NDArray[np.float64]]:
            if A is None and b is None:
                return sp.csr_matrix((0, n)), np.zeros(0)
            if A is None or b is None:
                raise InputError(f"LP: A_{what} and b_{what} must be given together")
            M = sp.csr_matrix(A, dtype=np.float64)
            bv = np.asarray(b, dtype=np.float64).ravel()
            if M.shape != (bv.size, n):
                raise InputError(
                    f"LP: A_{what} has shape {M.shape}, expected ({bv.size}, {n}) "
                    f"from b_{what} and c"
                )
            if not (np.all(np.isfinite(M.data)) and np.all(np.isfinite(bv))):
                raise InputError(f"LP: A_{what} or b_{what} has non-finite entries")
            return M, bv

        Aub, bub = mat(A_ub, b_ub, "ub")
        Aeq, beq = mat(A_eq, b_eq, "eq")
        lbv = np.broadcast_to(np.asarray(lb, dtype=np.float64), (n,)).copy()
        ubv = np.broadcast_to(np.asarray(ub, dtype=np.float64), (n,)).copy()
        if np.any(np.isnan(lbv)) or np.any(np.isnan(ubv)):
            raise InputError("LP: bounds contain NaN")
        integ = None
        if integrality is not None:
            integ = np.broadcast_to(np.asarray(integrality, dtype=bool), (n,)).copy()
        return cls(cv, Aub, bub, Aeq, beq, lbv, ubv, integ)


@dataclass
class LPResult:
    """Outcome of :meth:`LinearProgram.solve`.

    Attributes
    ----------
    status : SolveStatus
        ``optimal`` (or ``optimal_inaccurate``), ``feasible`` for a point that satisfies
        every constraint but was not proven optimal (a solve stopped at a limit), or a
        failure (``infeasible``, ``unbounded``, ``iteration_limit``, ``time_limit``,
        ``error``).
    x : ndarray, shape (n,) or None
        The solution (``None`` unless the solver returned a primal point).
    objective : float
        :math:`c^\\top x` (``nan`` without a solution).
    raw_status : str
        The solver's own status (e.g. ``"kOptimal"``).
    solver : str
        Backend name (plus the cvxpy solver, e.g. ``"cvxpy:HIGHS"``).
    time : float
        Wall time in seconds.
    """

    status: SolveStatus
    x: NDArray[np.float64] | None
    objective: float
    raw_status: str
    solver: str
    time: float


class LinearProgram(Backend):
    """Abstract LP / MILP backend (``kind = "lp"``).

    Capabilities: ``"lp"`` (continuous problems), ``"milp"`` (integrality).
    """

    kind: ClassVar[str] = "lp"

    def solve(
        self,
        c: ArrayLike,
        *,
        A_ub: ArrayLike | sp.spmatrix | None = None,
        b_ub: ArrayLike | None = None,
        A_eq: ArrayLike | sp.spmatrix | None = None,
        b_eq: ArrayLike | None = None,
        lb: ArrayLike = 0.0,
        ub: ArrayLike = np.inf,
        integrality: ArrayLike | None = None,
    ) -> LPResult:
        r"""Solve :math:`\min c^\top x` s.t. :math:`A_{eq}x=b_{eq}`, :math:`A_{ub}x\le b_{ub}`,
        :math:`\ell\le x\le u`, optional integrality.

        Parameters
        ----------
        c : array_like, shape (n,)
        A_ub : array_like or sparse, shape (m_ub, n), optional
        b_ub : array_like, shape (m_ub,), optional
        A_eq : array_like or sparse, shape (m_eq, n), optional
        b_eq : array_like, shape (m_eq,), optional
        lb, ub : float or array_like, shape (n,)
            Bounds; default :math:`0 \le x < \infty`.
        integrality : array_like of bool, shape (n,), optional
            Integral variables (``"milp"`` backends only).

        Returns
        -------
        LPResult
            Check it with :func:`~polarinterp.status.require_optimal`.

        Raises
        ------
        InputError
            Inconsistent shapes or non-finite data.
        PluginError
            Integrality requested from a backend without ``"milp"``.
        """
        prob = LPProblem.build(
            c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, lb=lb, ub=ub, integrality=integrality
        )
        return self.solve_problem(prob)

    def solve_problem(self, prob: LPProblem) -> LPResult:
        """Solve an already validated :class:`LPProblem` (see :meth:`solve`).

        Calls :meth:`_solve`, times it, and reports a limit status whose point is
        feasible (:meth:`LPProblem.violation` ``<=`` :data:`FEASIBILITY_TOL`) as
        ``feasible`` (the solver's own status stays in ``raw_status``).
        """
        if prob.is_mip and "milp" not in self.capabilities:
            raise PluginError(
                f"lp backend '{self.name}' cannot solve mixed-integer problems (it lacks "
                "the 'milp' capability); choose a MILP backend such as 'highs-milp'"
            )
        note("lp", self.name, "solve")
        t0 = time.perf_counter()
        # The minimiser does not change when c is scaled by a positive constant; solvers
        # do, though: HiGHS treats costs >= 1e20 as infinite and costs below its
        # tolerances (1e-7) as zero, so a mesh in other units (D² ~ 1e24 or 1e-60) would
        # fail or match arbitrarily. Solve with max|c| = 1 and report c·x unscaled.
        cmax = float(np.abs(prob.c).max(initial=0.0))
        scaled = cmax > 0.0 and cmax != 1.0
        with third_party_errors(self, f"lp backend '{self.name}'", "solve"):
            result = self._solve(dataclasses.replace(prob, c=prob.c / cmax) if scaled else prob)
        if scaled:
            result.objective = float(result.objective) * cmax
        result.time = time.perf_counter() - t0
        limits = (SolveStatus.ITERATION_LIMIT, SolveStatus.TIME_LIMIT)
        if result.status in limits and result.x is not None:
            if prob.violation(result.x) <= FEASIBILITY_TOL:
                result.status = SolveStatus.FEASIBLE
                result.objective = float(prob.c @ np.asarray(result.x, dtype=np.float64))
        return result

    @abstractmethod
    def _solve(self, prob: LPProblem) -> LPResult:
        """Backend hook: solve a validated problem.

        Parameters
        ----------
        prob : LPProblem
            float64 ``c``, CSR ``A_ub`` / ``A_eq`` (possibly with 0 rows), ``b_ub``,
            ``b_eq``, explicit bounds ``lb`` / ``ub`` (:math:`\\pm\\infty` allowed),
            ``integrality`` (only when the backend has ``"milp"``).

        Returns
        -------
        LPResult
            ``status`` mapped to :class:`~polarinterp.status.SolveStatus`, ``x`` of shape
            ``(n,)`` (or ``None`` without a primal point), ``objective`` :math:`c^\\top x`,
            the solver's ``raw_status``, ``solver`` (the backend's name); ``time`` may
            be 0 (the caller sets it).
        """


def signed_transport_lp(
    D2: ArrayLike, q0: ArrayLike, q1: ArrayLike, *, integral: bool = False
) -> tuple[LPProblem, int, int]:
    r"""The signed optimal-transport LP of §5 (eq. 4/5).

    .. math::

        \min_{R,S\ge 0} \sum_{ij} D^2_{ij}(R_{ij}+S_{ij}) \quad\text{s.t.}\quad
        \sum_j (R-S)_{ij} = q^0_i,\;\; \sum_i (R-S)_{ij} = q^1_j,

    with :math:`R, S \in \mathbb{R}^{m\times n}_{\ge 0}` (``R`` carries positive,
    ``S`` negative charge) and the variable vector
    :math:`x = (\mathrm{vec}\,R, \mathrm{vec}\,S)` in row-major order.

    Parameters
    ----------
    D2 : array_like, shape (m, n)
        Squared (geodesic) distances, non-negative.
    q0 : array_like, shape (m,)
        Signed supplies (indices at the source singularities).
    q1 : array_like, shape (n,)
        Signed demands; :math:`\sum q^0 = \sum q^1` is needed for feasibility.
    integral : bool, default False
        Mark every variable integral (the MILP).

    Returns
    -------
    problem : LPProblem
        ``2 m n`` variables, ``m + n`` equalities.
    m, n : int
        To reshape: ``R = x[:m*n].reshape(m, n)``, ``S = x[m*n:].reshape(m, n)``.
    """
    D = np.asarray(D2, dtype=np.float64)
    if D.ndim != 2:
        raise InputError(f"signed transport: D2 must be 2-D, got shape {D.shape}")
    m, n = D.shape
    a = np.asarray(q0, dtype=np.float64).ravel()
    b = np.asarray(q1, dtype=np.float64).ravel()
    if a.size != m or b.size != n:
        raise InputError(
            f"signed transport: q0 has {a.size} and q1 {b.size} entries, D2 is {m}x{n}"
        )
    A = transport_constraints(m, n)
    c = np.concatenate([D.ravel(), D.ravel()])
    prob = LPProblem.build(
        c,
        A_eq=A,
        b_eq=np.concatenate([a, b]),
        lb=0.0,
        ub=np.inf,
        integrality=np.ones(2 * m * n, dtype=bool) if integral else None,
    )
    return prob, m, n


def transport_constraints(m: int, n: int) -> sp.csr_matrix:
    r"""The equality rows of :func:`signed_transport_lp`, ``[[K_r, −K_r], [K_c, −K_c]]``.

    ``K_r = I_m ⊗ 1_nᵀ`` ``(m, mn)`` sums :math:`R_{ij}` over ``j``, ``K_c = 1_mᵀ ⊗ I_n``
    ``(n, mn)`` over ``i``. Built from index arrays as a CSR matrix with sorted indices:
    the entries of scipy's ``kron``, ``hstack`` and ``vstack`` of those blocks, which
    took ~1 ms for a handful of singularities, more than the LP's solve (for ``n = 2``
    scipy's ``kron`` also stored explicit zeros, which HiGHS drops: its solutions are
    the same bits, ``tests/test_transport_constraints.py``).

    Parameters
    ----------
    m, n : int
        Sources and targets.

    Returns
    -------
    csr_matrix, shape (m + n, 2 m n)
        Row ``i < m``: ``+1`` at ``i n + j`` and ``−1`` at ``m n + i n + j`` for every
        ``j``; row ``m + j``: ``+1`` at ``i n + j`` and ``−1`` at ``m n + i n + j`` for
        every ``i``.
    """
    mn = m * n
    itype = np.int32 if 2 * mn < np.iinfo(np.int32).max else np.int64
    base = np.arange(mn, dtype=itype).reshape(m, n)
    indices = np.concatenate([
        np.concatenate([base, base + mn], axis=1).ravel(),  # rows: R's then S's entries
        np.concatenate([base.T, base.T + mn], axis=1).ravel(),  # columns
    ])  # fmt: skip
    data = np.concatenate([
        np.tile(np.repeat([1.0, -1.0], n), m),
        np.tile(np.repeat([1.0, -1.0], m), n),
    ])  # fmt: skip
    indptr = np.zeros(m + n + 1, dtype=itype)
    np.cumsum(np.concatenate([np.full(m, 2 * n), np.full(n, 2 * m)]), out=indptr[1:])
    A = sp.csr_matrix((data, indices, indptr), shape=(m + n, 2 * mn))
    A.has_sorted_indices = True
    return A
