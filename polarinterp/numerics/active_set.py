r"""The legalisation's patch QP solved exactly by a primal–dual active set.

:func:`polarinterp.numerics.legalize.legal_correction` solves, per frame and patch,

.. math::

    \min_x \tfrac12 \sum_i w_i x_i^2 \quad\text{s.t.}\quad E x = 0,\qquad
    l \le D x \le u,

with ``w > 0`` (face areas), ``D = d_1^⊤[C, P]`` (at most two entries a row) and ``E`` the
generator constraints on the patch. Because the objective is a weighted norm, the optimum
is determined by its *active set* ``S`` (the rows held at a bound, with the side ``s``):
with ``A = [D_S; E]`` and targets ``t`` (``u`` or ``l`` on ``S``, ``0`` on ``E``),

.. math::

    x = -W^{-1} A^⊤ y,\qquad (A W^{-1} A^⊤)\, y = -t,

an equality-constrained least-norm problem of the size of the active set (tens of rows
where the patch has thousands of faces), solved densely on the few faces that ``A``
touches. :func:`solve_active_set` guesses ``S`` (the rows ``x = 0`` violates, plus a
*hint*: the active set of the previous frame, which differs little from this one),
then updates it as the primal–dual active-set method does (rows with a multiplier of the
wrong sign leave, violated rows enter) until the Karush–Kuhn–Tucker conditions hold:
primal feasibility to :data:`FEAS_TOL`, the multipliers' signs, the active rows at their
bound. An empty active set (``x = 0``, e.g. after every hinted row left) is checked
like any other. The weights are divided by their largest first: ``x`` does not depend
on their scale, the multipliers do (``λ ∝ w``), and the sign test must mean the same for
face areas in mm² as in m².

Those conditions characterise the unique optimum of this strictly convex QP, so what
is returned is the same solution an interior-point solver approaches (Clarabel,
which the caller falls back to when this does not settle: a repeated active set, more
than :data:`MAX_ITER` updates, more than :data:`MAX_ACTIVE` active rows, or dependent
equality rows that contradict each other; and, on the same patch, when the point fails its
own bounds check), exact to rounding where Clarabel stops at its tolerance.

Dependent active rows — every edge round a vertex held at its bound, whose rows of
``d1ᵀ`` sum to zero — are solved on a maximal independent subset found by Cholesky with
complete pivoting. The rows it leaves out get multiplier 0, which the KKT conditions
allow when their targets agree with the others' (the vertex's holonomy at its capacity).
When they do not, the rows left out leave the active set, as a row with a wrong-sign
multiplier does, and are checked like any other row at the next point; the KKT test at
the end is what makes the point the optimum, however the set was reached.

Measured on the QPs of the Fig. 16 runs (chinese lion: 49 patches of 300–4900 faces,
9–115 active rows, 2–7 updates each; in three, the active set came to hold every edge
round a vertex with contradicting targets and settled once one of them left, where
Clarabel used to take over): the same optimum as Clarabel's to its tolerance
(:mod:`tests.test_active_set`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from polarinterp.numerics.patch_qp import rows_coo

__all__ = ["ActiveSet", "solve_active_set"]

#: Largest violation of a bound accepted as feasible (radians; the caller verifies the
#: result to 1e-6 rad, as it does Clarabel's).
FEAS_TOL = 1e-10
#: Active-set updates before giving up (the caller then solves by interior point).
MAX_ITER = 25
#: Largest active set solved densely (rows); beyond it the caller's interior point.
MAX_ACTIVE = 600


@dataclass
class ActiveSet:
    """Rows held at a bound: ``rows`` (indices into ``D``'s rows), ``sign`` (+1 at ``u``,
    −1 at ``l``), and ``iterations`` (the updates it took)."""

    rows: np.ndarray
    sign: np.ndarray
    iterations: int = 0


class _DependentRowsError(Exception):
    """The active rows are dependent and their targets contradict each other: ``left``
    are the active rows (positions in ``S``) a maximal independent subset leaves out."""

    def __init__(self, left: np.ndarray) -> None:
        super().__init__(left)
        self.left = left


def _solve_equality(
    w: np.ndarray, D: sp.csr_matrix, E: sp.csr_matrix | None, S: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Least-norm ``x`` with ``D_S x = t``, ``E x = 0``: ``(x, y_S)``.

    Dependent rows (e.g. every edge round a vertex held at its bound: their rows of
    ``d1ᵀ`` sum to zero) are solved on a maximal independent subset (:func:`_independent`);
    the rows left out get multiplier 0, which is right when their targets agree with the
    others'. When they do not, :class:`_DependentRowsError` names the rows left out.
    """
    r, c, v = rows_coo(D, S)
    nS = S.size
    if E is not None and E.shape[0]:
        er, ec, ev = E.row, E.col, E.data  # COO
        r = np.concatenate([r, nS + er])
        c = np.concatenate([c, ec])
        v = np.concatenate([v, ev])
        nrow = nS + E.shape[0]
    else:
        nrow = nS
    cols, lc = np.unique(c, return_inverse=True)
    A = np.zeros((nrow, cols.size))
    np.add.at(A, (r, lc), v)
    Aw = A / w[cols]
    K = Aw @ A.T
    rhs = np.zeros(nrow)
    rhs[:nS] = -t
    try:
        cf = sla.cho_factor(K, lower=True, check_finite=False)
        y = sla.cho_solve(cf, rhs, check_finite=False)
        xc = -(Aw.T @ y)
    except (np.linalg.LinAlgError, sla.LinAlgError):
        xc = None
    if xc is None or not _meets(A, xc, rhs):
        # dependent (or nearly dependent) rows: the solve did not reproduce the targets
        y, left = _independent(K, rhs)
        xc = -(Aw.T @ y)
        if not _meets(A, xc, rhs):
            raise _DependentRowsError(left[left < nS])
    x = np.zeros(w.size)
    x[cols] = xc
    return x, y[:nS]


def _meets(A: np.ndarray, xc: np.ndarray, rhs: np.ndarray) -> bool:
    """Whether ``xc`` meets every row's target (``A xc = -rhs``) to :data:`FEAS_TOL`."""
    return bool(np.all(np.isfinite(xc)) and np.abs(A @ xc + rhs).max(initial=0.0) <= FEAS_TOL)


def _independent(K: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``y`` with ``K y = rhs`` on a maximal independent set of rows, 0 on the others
    (``left``, sorted).

    ``K = A W⁻¹ Aᵀ`` is positive semidefinite; Cholesky with complete pivoting (LAPACK
    ``dpstrf``, its default tolerance) finds ``rank`` rows ``k`` whose block is positive
    definite, ``K[k][:, k] = L Lᵀ``. The caller checks that the rows left out are met.
    """
    c, piv, rank, info = sla.lapack.dpstrf(K, lower=1)
    if info < 0:  # an illegal argument: not a numerical outcome
        raise np.linalg.LinAlgError(f"dpstrf: argument {-info} illegal")
    order = piv - 1  # LAPACK's pivots count from 1
    keep = order[:rank]
    y = np.zeros(K.shape[0])
    if rank:
        L = np.tril(c[:rank, :rank])
        y[keep] = sla.cho_solve((L, True), rhs[keep], check_finite=False)
    return y, np.sort(order[rank:])


def solve_active_set(
    w: np.ndarray,
    D: sp.csr_matrix,
    lo: np.ndarray,
    hi: np.ndarray,
    E: sp.coo_matrix | None = None,
    hint: ActiveSet | None = None,
) -> tuple[np.ndarray, ActiveSet] | None:
    """``argmin ½ Σ w_i x_i²`` s.t. ``E x = 0``, ``lo ≤ D x ≤ hi``, or ``None`` (unsettled).

    Parameters
    ----------
    w : (p,) float
        Positive weights.
    D : csr_matrix, shape (m, p)
        The bounded rows (sorted indices).
    lo, hi : (m,) float
        Bounds, ``lo < hi``.
    E : coo_matrix, shape (q, p), optional
        Equality rows (right-hand side zero).
    hint : ActiveSet, optional
        A guess of the active set (rows of ``D`` and sides), e.g. a neighbouring
        frame's; any guess gives the same optimum, a good one in fewer updates.

    Returns
    -------
    x : (p,) float
        The optimum (KKT conditions verified, see module notes).
    active : ActiveSet
        Its active set.

    ``None`` when the active set did not settle (see module notes): the caller solves
    the QP otherwise.
    """
    m = D.shape[0]
    # x does not change with the scale of w, the multipliers do (λ ∝ w): normalised, the
    # sign test below means the same for face areas in mm² as in m² (w ~ 1e-12)
    w = np.asarray(w, dtype=float)
    w = w / w.max(initial=0.0) if w.size else w
    side = np.zeros(m, dtype=np.int8)  # +1 upper, −1 lower, 0 inactive
    side[hi < 0.0] = 1  # x = 0 violates these
    side[lo > 0.0] = -1
    if hint is not None and hint.rows.size:
        keep = side[hint.rows] == 0
        side[hint.rows[keep]] = hint.sign[keep]
    seen: set[bytes] = set()
    for it in range(1, MAX_ITER + 1):
        S = np.flatnonzero(side)
        if S.size > MAX_ACTIVE:
            return None
        key = side.tobytes()
        if key in seen:  # cycling
            return None
        seen.add(key)
        s = side[S]
        if S.size == 0:  # nothing held at a bound: x = 0, checked like any other point
            x, lam = np.zeros(w.size), np.zeros(0)
        else:
            t = np.where(s > 0, hi[S], lo[S])
            try:
                x, lam = _solve_equality(w, D, E, S, t)
            except _DependentRowsError as dep:
                if not dep.left.size:  # only equality rows left out: not ours to drop
                    return None
                side[S[dep.left]] = 0  # they leave; checked as any row at the next point
                continue
        Dx = D @ x
        over = Dx > hi + FEAS_TOL
        under = Dx < lo - FEAS_TOL
        # KKT: Wx + D_Sᵀλ + Eᵀμ = 0 with λ ≥ 0 at an upper bound, ≤ 0 at a lower one
        wrong = s * lam < -1e-12 * max(1.0, float(np.abs(lam).max(initial=0.0)))
        if not (over.any() or under.any() or wrong.any()):
            return x, ActiveSet(S, s.astype(np.int8), it)
        side[S[wrong]] = 0
        side[over] = 1
        side[under] = -1
    return None
