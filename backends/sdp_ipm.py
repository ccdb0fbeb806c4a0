r"""The synchronisation SDP (eq. 9) by a dedicated primal-dual interior-point method.

The relaxation of :mod:`polarinterp.backend_kinds.sdp` in standard form, over a complex
Hermitian :math:`Y` of order :math:`s` (:math:`s = m + 1` with the border of fixed nodes,
else :math:`m`):

.. math::

    \min_Y \ \operatorname{Re}\operatorname{tr}(\hat C Y) \quad\text{s.t.}\quad
    \langle A_j, Y\rangle = b_j,\ \ Y \succeq 0, \qquad
    \max_{y,\,Z} \ b^\top y \quad\text{s.t.}\quad Z = \hat C - \textstyle\sum_j y_j A_j \succeq 0,

with :math:`\hat C = -C` (bordered), :math:`\langle A, Y\rangle = \operatorname{Re}
\operatorname{tr}(AY)`, the constraints :math:`Y_{ii} = 1` and, per fixed node
:math:`p`, :math:`\operatorname{Re} Y_{p0} = \operatorname{Re} a_p`,
:math:`\operatorname{Im} Y_{p0} = \operatorname{Im} a_p`. Every :math:`A_j` has one or
two entries, so the Schur complement :math:`M_{ij} = \langle A_i, X A_j Z^{-1}\rangle`
of the HKM direction is formed entrywise in :math:`O(s^2)` and each iteration costs two
Cholesky factorisations and a few products of order :math:`s` (the time chain of n = 50
frames: :math:`s = 52`).

The fixed nodes are eliminated first (:func:`_fixed_elimination`): a feasible
:math:`Y` has column :math:`p` equal to :math:`a_p` times the border's, so
:math:`Y = T W T^H` and only :math:`W_{ii} = 1` remain. The bordered equality constraints
themselves leave no strictly feasible point (every 2×2 minor
:math:`[1, a_p; \bar a_p, 1]` is singular), and on lion at n = 50 the iteration on them
stalled at a primal residual of 3e-6 and lost definiteness (``LinAlgError``), depending on
the rounding of its input (BLAS threads, Poisson backend).

Mehrotra's predictor–corrector from the infeasible start :math:`Y = Z = I`: the
predictor (σ = 0) gives the affine steps, :math:`σ = (μ_{aff}/μ)^3`, and the corrector
adds the second-order term; steps are 0.98 of the distance to the boundary of the cone
(eigenvalues of :math:`L^{-1}\,dY\,L^{-H}`). It stops when the relative primal and dual
residuals and the relative gap :math:`|p - d| / (1 + |p| + |d|)` are all below ``tol``
(status ``optimal``), or after ``max_iter`` iterations (``iteration_limit``). This is what
the paper's MOSEK did for eq. 9; SCS, a first-order method, needs hundreds to thousands
of iterations on these chains (0.9–22 s on the Fig. 16 meshes) where this takes 15–30.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.sdp import (
    SDPResult,
    SemidefiniteProgram,
    SyncProblem,
    round_solution,
)
from polarinterp.status import SolveStatus

__all__ = ["IPMSDP", "IPMOptions"]


class IPMOptions(BaseModel):
    """Options of :class:`IPMSDP`.

    Attributes
    ----------
    tol : float
        Relative primal/dual residual and gap at which the solve stops.
    max_iter : int
        Iteration limit.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    tol: float = Field(1e-9, gt=0)
    max_iter: int = Field(100, ge=1)


def _constraints(
    prob: SyncProblem,
) -> tuple[int, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray, NDArray]:
    """Constraint entries ``(s, con, row, col, val, b)``: ``A_con[e][row[e], col[e]] = val[e]``.

    ``⟨A_j, Y⟩ = Re Σ_{e: con[e] = j} val[e] · Y[col[e], row[e]]``.
    """
    m = prob.m
    bordered = prob.fixed_index.size > 0
    s = m + 1 if bordered else m
    con, row, col, val = list(range(s)), list(range(s)), list(range(s)), [1.0 + 0j] * s
    b = [1.0] * s  # Y_ii = 1
    for p, a in zip(prob.fixed_index + 1, prob.fixed_value, strict=True):
        j = len(b)
        # Re Y_p0: A = (e_p e_0ᵀ + e_0 e_pᵀ)/2;  Im Y_p0: A = i (e_p e_0ᵀ − e_0 e_pᵀ)/2
        for c_, r, c, v in ((j, int(p), 0, 0.5), (j, 0, int(p), 0.5),
                            (j + 1, int(p), 0, 0.5j), (j + 1, 0, int(p), -0.5j)):  # fmt: skip
            con.append(c_)
            row.append(r)
            col.append(c)
            val.append(complex(v))
        b += [float(a.real), float(a.imag)]
    return (
        s,
        np.array(con, dtype=np.int64),
        np.array(row, dtype=np.int64),
        np.array(col, dtype=np.int64),
        np.array(val, dtype=np.complex128),
        np.array(b, dtype=np.float64),
    )


def _fixed_elimination(prob: SyncProblem) -> NDArray[np.complex128]:
    r"""``T`` ``(m+1, 1+|free|)`` with ``Y = T W Tᴴ`` for the bordered problem's feasible ``Y``.

    ``Y ⪰ 0`` with unit diagonal and :math:`Y_{p0} = a_p`, :math:`|a_p| = 1`, forces
    column ``p`` to be :math:`a_p` times the border's column: the fixed nodes are not
    unknowns. ``T`` maps the border and the free nodes to all ``m + 1`` (``a_p``
    normalised to modulus 1, as the problem validated it to 1e-8).
    """
    m = prob.m
    fixed = np.asarray(prob.fixed_index, dtype=np.int64)
    a = np.asarray(prob.fixed_value, dtype=np.complex128)
    free = np.setdiff1d(np.arange(m), fixed)
    T = np.zeros((m + 1, 1 + free.size), dtype=np.complex128)
    T[0, 0] = 1.0
    T[fixed + 1, 0] = a / np.abs(a)
    T[free + 1, 1 + np.arange(free.size)] = 1.0
    return T


def _direction(state: tuple, sigma_mu: float, corr: NDArray | None) -> tuple[NDArray, ...]:
    """The HKM step: ``A(dX) = r_p``, ``Σ dy_j A_j + dZ = R_d``,
    ``X dZ + dX Z = σμ I − X Z − corr`` (``corr`` the predictor's ``dX dZ``)."""
    X, Z, Zi, Rd, rp, M, A_of, A_adj = state
    Rc = sigma_mu * np.eye(X.shape[0]) - X @ Z
    if corr is not None:
        Rc = Rc - corr
    G = Rc @ Zi  # dX = G − X dZ Z⁻¹
    dy = np.linalg.solve(M, rp - A_of(G - X @ Rd @ Zi))
    dZ = Rd - A_adj(dy)
    dX = G - X @ dZ @ Zi
    return 0.5 * (dX + dX.conj().T), dy, dZ


class IPMSDP(SemidefiniteProgram):
    """Primal-dual interior point (HKM direction, Mehrotra predictor–corrector) for eq. 9.

    Capabilities: ``complex_hermitian``, ``fixed``, ``relaxation``. Dense numpy; meant
    for the synchronisation's small matrices (order = frames + 1).
    """

    name: ClassVar[str] = "ipm"
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {"complex_hermitian", "fixed", "relaxation"}
    )
    requires: ClassVar[tuple[str, ...]] = ("numpy",)
    extra: ClassVar[str | None] = "numpy"
    Options: ClassVar[type[BaseModel]] = IPMOptions
    options: IPMOptions

    def _solve(self, prob: SyncProblem) -> SDPResult:
        s, con, row, col, val, b = _constraints(prob)
        bordered = prob.fixed_index.size > 0
        off = 1 if bordered else 0
        scale = float(np.abs(prob.C).max()) or 1.0  # the objective's scale: X is unchanged
        Chat = np.zeros((s, s), dtype=np.complex128)
        Chat[off:, off:] = -prob.C / scale
        T = None
        if bordered:  # eliminate the fixed nodes: Y = T W Tᴴ, only W_ii = 1 remain
            T = _fixed_elimination(prob)
            Chat = T.conj().T @ Chat @ T
            Chat = 0.5 * (Chat + Chat.conj().T)
            s = T.shape[1]
            con = row = col = np.arange(s, dtype=np.int64)
            val = np.ones(s, dtype=np.complex128)
            b = np.ones(s)
        nc = b.size
        S = np.zeros((nc, con.size))  # constraint ← entry incidence
        S[con, np.arange(con.size)] = 1.0

        def A_of(Y: NDArray) -> NDArray:  # ⟨A_j, Y⟩ = Re Σ_e val_e Y[col_e, row_e]
            return S @ np.real(val * Y[col, row])

        def A_adj(y: NDArray) -> NDArray:  # Σ_j y_j A_j (Hermitian)
            out = np.zeros((s, s), dtype=np.complex128)
            np.add.at(out, (row, col), y[con] * val)
            return out

        def max_step(Y: NDArray, dY: NDArray) -> float:
            Lc = np.linalg.cholesky(Y)
            Li = np.linalg.inv(Lc)
            ev = np.linalg.eigvalsh(Li @ dY @ Li.conj().T)
            lo = float(ev.min())
            return 1.0 if lo >= 0 else min(1.0, -1.0 / lo)

        X = np.eye(s, dtype=np.complex128)
        Z = np.eye(s, dtype=np.complex128)
        y = np.zeros(nc)
        nb, nC = 1.0 + np.linalg.norm(b), 1.0 + np.linalg.norm(Chat)
        status, it = SolveStatus.ITERATION_LIMIT, 0
        raw = f"max_iter {self.options.max_iter} reached"
        tol = self.options.tol
        for it in range(1, self.options.max_iter + 1):
            rp = b - A_of(X)
            Rd = Chat - A_adj(y) - Z
            mu = float(np.real(np.trace(X @ Z))) / s
            pobj = float(np.real(np.trace(Chat @ X)))
            dobj = float(b @ y)
            gap = abs(pobj - dobj) / (1.0 + abs(pobj) + abs(dobj))
            if np.linalg.norm(rp) / nb < tol and np.linalg.norm(Rd) / nC < tol and gap < tol:
                status, raw = SolveStatus.OPTIMAL, f"converged in {it - 1} iterations"
                break
            try:
                X, y, Z = _ipm_step(X, y, Z, Rd, rp, mu, (val, col, row, S), A_of, A_adj,
                                    max_step)  # fmt: skip
            except np.linalg.LinAlgError as err:  # a tol float64 cannot reach: the last
                # iterate (its residuals above) is what there is
                worst = max(np.linalg.norm(rp) / nb, np.linalg.norm(Rd) / nC, gap)
                status = (SolveStatus.OPTIMAL_INACCURATE if worst < 1e-6
                          else SolveStatus.ERROR)  # fmt: skip
                raw = (f"stopped at iteration {it}: {err} (tol {tol:g} is below what float64 "
                       f"reaches here; worst relative residual {worst:.2g})")
                break
        if T is not None:
            X = T @ X @ T.conj().T
            X = 0.5 * (X + X.conj().T)
        Xr = X[off:, off:] if bordered else X
        return SDPResult(
            status=status,
            X=Xr,
            objective=float(np.real(np.trace(prob.C @ Xr))),
            raw_status=raw,
            rounded=round_solution(prob, X, bordered),
            solver=self.name,
        )


def _ipm_step(
    X: NDArray, y: NDArray, Z: NDArray, Rd: NDArray, rp: NDArray, mu: float,
    M_parts: tuple[NDArray, NDArray, NDArray, Any], A_of: Any, A_adj: Any, max_step: Any,
) -> tuple[NDArray, NDArray, NDArray]:  # fmt: skip
    """One predictor–corrector step from ``(X, y, Z)``; ``LinAlgError`` when an iterate is
    no longer numerically positive definite (a ``tol`` below what float64 reaches)."""
    val, col, row, S = M_parts
    s = X.shape[0]
    Zi = np.linalg.inv(Z)
    Zi = 0.5 * (Zi + Zi.conj().T)
    # M_ij = Re Σ_{e∈i} Σ_{f∈j} val_e val_f X[col_e, row_f] Zi[col_f, row_e]
    E = np.real(val[:, None] * val[None, :] * X[np.ix_(col, row)] * Zi[np.ix_(col, row)].T)
    M = S @ E @ S.T
    M = 0.5 * (M + M.T)  # positive definite; near the optimum ill-conditioned: LU
    state = (X, Z, Zi, Rd, rp, M, A_of, A_adj)
    dXa, _, dZa = _direction(state, 0.0, None)
    ap, ad = max_step(X, dXa), max_step(Z, dZa)
    mu_aff = float(np.real(np.trace((X + ap * dXa) @ (Z + ad * dZa)))) / s
    sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
    dX, dy, dZ = _direction(state, sigma * mu, dXa @ dZa)
    ap, ad = 0.98 * max_step(X, dX), 0.98 * max_step(Z, dZ)
    X = X + ap * dX
    X = 0.5 * (X + X.conj().T)
    Z = Z + ad * dZ
    return X, y + ad * dy, 0.5 * (Z + Z.conj().T)
