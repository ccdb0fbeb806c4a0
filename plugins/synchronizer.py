r"""Synchronizers (§9, eq. 9): ``chain`` (exact), ``eigen`` (Singer 2011), ``sdp`` (the paper).

With per-frame unit power forms :math:`w^k` and rotations :math:`z_k = e^{iγ_k}`
(the representative turns by :math:`γ_k/N`), maximise :math:`z^* C z` over
:math:`|z_k| = 1` with :math:`z_0, z_n` fixed (:mod:`polarinterp.numerics.power_forms`
builds ``C``, tridiagonal for a chain of frames). With
:math:`c_k = \langle w^k, w^{k-1}\rangle = |c_k| e^{iφ_k}` and
:math:`δ_k = γ_{k-1} - γ_k + φ_k`, this is
:math:`\max \sum_k |c_k|\cos δ_k` s.t. :math:`\sum_k δ_k = Φ + 2πm`
(:math:`Φ = γ_0 - γ_n + \sum φ_k`, any winding ``m``).

Implementations
---------------
``chain`` (an improvement over the paper, exact)
    Stationarity equalises :math:`|c_k| \sin δ_k = λ`; at most one link (the weakest)
    may have :math:`\cos δ_k < 0`. For every winding and both branch patterns the
    multiplier is found by bracketing and Brent's method; the best candidate wins.
``eigen``
    Singer's spectral relaxation (:class:`polarinterp.backends.sdp_eig.EigenSync`).
``sdp``
    The semidefinite relaxation (9) through the stage's ``sdp`` backend (default
    ``scs``; the paper).

Fixed values are returned exactly. Option ``weights`` (every synchroniser): the face
weights of the power forms the runner builds the problem from, ``"uniform"`` (the paper)
or ``"area"`` (each face weighted by its area).

Status. ``chain`` is exact (``optimal``). ``eigen`` and ``sdp`` round a relaxation, so
they declare the ``heuristic`` capability: ``sdp`` reports ``optimal`` only when the
relaxation is tight (its optimum, an upper bound, exceeds the rounded objective by at
most ``1e-6`` relative: a certificate), ``eigen`` (whose relaxation value is no bound)
always ``feasible``.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.errors import InputError, SolverError
from polarinterp.numerics.roots import brent_root
from polarinterp.stages.synchronizer import (
    Synchronization,
    SynchronizationProblem,
    Synchronizer,
)

__all__ = [
    "ChainSynchronizer",
    "EigenSynchronizer",
    "SDPSynchronizer",
    "SDPSynchronizerOptions",
    "SynchronizerOptions",
    "chain_sync_angles",
]


class SynchronizerOptions(BaseModel):
    """Options of every built-in synchroniser.

    Attributes
    ----------
    weights : {"uniform", "area"}, default "uniform"
        Face weights of the power forms of eq. 9 (read by the runner when it builds the
        :class:`~polarinterp.stages.SynchronizationProblem`): 1 per face (the paper) or
        ``√area``, so that the objective is an area integral.
    """

    model_config = ConfigDict(extra="forbid")

    weights: Literal["uniform", "area"] = "uniform"


class SDPSynchronizerOptions(SynchronizerOptions):
    """Options of ``sdp``.

    Attributes
    ----------
    accept_inaccurate : bool
        Use the rounded answer even when the solver stopped inaccurate or at a limit and
        its relaxation bound certifies nothing (:func:`polarinterp.status.check_relaxation`);
        default ``False``: such a result fails the stage. A limited status is reported
        either way (``report.json`` ``warnings``).
    """

    accept_inaccurate: bool = Field(False, strict=True)


def _objective(C: np.ndarray, z: np.ndarray) -> float:
    return float(np.real(np.vdot(z, C @ z)))


def _pin(z: np.ndarray, problem: SynchronizationProblem) -> np.ndarray:
    z = np.asarray(z, dtype=np.complex128).copy()
    z /= np.maximum(np.abs(z), 1e-300)
    idx = np.asarray(problem.fixed_index, dtype=np.int64)
    z[idx] = np.asarray(problem.fixed_value, dtype=np.complex128)
    return z


#: Relative relaxation gap below which a rounded SDP answer is certified optimal.
TIGHT_GAP = 1e-6


def _relaxed(
    problem: SynchronizationProblem, backend: Any, accept_inaccurate: bool = False
) -> Synchronization:
    from polarinterp.status import LIMITED, SolveStatus, check_relaxation

    problem.validate()
    C = np.asarray(problem.C, dtype=np.complex128)
    fixed = {
        int(i): complex(v)
        for i, v in zip(
            np.asarray(problem.fixed_index), np.asarray(problem.fixed_value), strict=True
        )
    }
    res = backend.solve(C, fixed=fixed)
    what = "frame synchronisation (eq. 9)"
    if res.rounded is None:
        raise SolverError(
            f"{what}: solver '{res.solver}' returned status '{res.status}' "
            f"(raw status: {res.raw_status}) and no solution"
        )
    z = _pin(np.asarray(res.rounded), problem)
    obj = _objective(C, z)
    check_relaxation(
        res, bound=float(res.objective), value=obj, what=what, accept_inaccurate=accept_inaccurate
    )
    gap = float(res.objective) - obj
    bound = "relaxation" in getattr(backend, "capabilities", frozenset())
    tight = bound and res.status == SolveStatus.OPTIMAL and gap <= TIGHT_GAP * max(1.0, abs(obj))
    if tight:
        status = SolveStatus.OPTIMAL
    elif res.status in LIMITED:  # the solver stopped early: say so (report warnings)
        status = SolveStatus(res.status)
    else:  # a feasible rounding the relaxation does not prove optimal
        status = SolveStatus.FEASIBLE
    return Synchronization(
        z=z,
        objective=obj,
        status=str(status),
        solver=str(res.solver),
        relaxation_gap=gap,
    )


class ChainSynchronizer(Synchronizer):
    """Exact solve of the time chain with both ends fixed (no SDP)."""

    name: ClassVar[str] = "chain"
    Options: ClassVar[type[BaseModel]] = SynchronizerOptions
    options: SynchronizerOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Global rotation per frame (see :class:`Synchronizer`).

        Raises
        ------
        InputError
            ``C`` is not a chain (tridiagonal) or the fixed frames are not exactly the
            first and the last.
        """
        problem.validate()
        C = np.asarray(problem.C, dtype=np.complex128)
        m = C.shape[0]
        idx = [int(i) for i in np.asarray(problem.fixed_index)]
        val = np.asarray(problem.fixed_value, dtype=np.complex128)
        if m < 2 or sorted(idx) != [0, m - 1]:
            raise InputError("synchronizer 'chain' needs exactly the first and last frames fixed")
        i, j = np.nonzero(C)  # O(nnz) memory: C is (n+1)², its chain 2n entries
        if (np.abs(i - j) != 1).any():
            raise InputError("synchronizer 'chain' needs a tridiagonal C with zero diagonal")
        fixed = dict(zip(idx, val, strict=True))
        c = C[np.arange(1, m), np.arange(m - 1)]
        gamma = chain_sync_angles(c, float(np.angle(fixed[0])), float(np.angle(fixed[m - 1])))
        z = _pin(np.exp(1j * gamma), problem)
        return Synchronization(
            z=z, objective=_objective(C, z), status="optimal", solver="chain-exact"
        )


class EigenSynchronizer(Synchronizer):
    """Top-eigenvector relaxation (Singer 2011), numpy only."""

    name: ClassVar[str] = "eigen"
    Options: ClassVar[type[BaseModel]] = SynchronizerOptions
    options: SynchronizerOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"heuristic"})

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Global rotation per frame by the spectral relaxation."""
        from polarinterp.backends.sdp_eig import EigenSync

        return _relaxed(problem, EigenSync())


class SDPSynchronizer(Synchronizer):
    """The semidefinite relaxation (9) through an ``sdp`` backend (the paper)."""

    name: ClassVar[str] = "sdp"
    Options: ClassVar[type[BaseModel]] = SDPSynchronizerOptions
    options: SDPSynchronizerOptions
    backend_kind: ClassVar[str | None] = "sdp"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"complex_hermitian", "fixed"})
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "heuristic"})

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Global rotation per frame by the SDP relaxation."""
        return _relaxed(problem, self.backend("sdp"), self.options.accept_inaccurate)


def chain_sync_angles(c: np.ndarray, gamma0: float, gamma_n: float) -> np.ndarray:
    r"""Exact maximiser of :math:`\sum_k \mathrm{Re}(e^{i(γ_{k-1}-γ_k)} c_k)` with ends fixed.

    Parameters
    ----------
    c : (n,) complex
        Link coefficients :math:`c_k = \langle w^k, w^{k-1}\rangle`.
    gamma0, gamma_n : float
        Fixed end rotations.

    Returns
    -------
    (n+1,) float
        :math:`γ_0 … γ_n` (:math:`γ_n` equal to ``gamma_n`` modulo :math:`2π`).
    """
    n = c.shape[0]
    a = np.abs(c)
    ph = np.angle(c)
    Phi = gamma0 - gamma_n + ph.sum()
    kstar = int(np.argmin(a))
    amin = float(a[kstar])
    best: tuple[float, np.ndarray] | None = None
    if amin <= 1e-14 * max(float(a.max(initial=0.0)), 1e-300):
        delta = np.zeros(n)
        delta[kstar] = Phi
        best = (0.0, delta)
    else:
        inv = np.empty(n)  # scratch of the root finder's evaluations

        def deltas(lam: float, flip: bool) -> np.ndarray:
            d = np.arcsin(np.clip(lam / a, -1.0, 1.0))
            if flip:
                d[kstar] = np.pi - d[kstar]
            return d

        def residual(lam: float, flip: bool, s: float) -> float:
            # deltas(lam, flip).sum() - s, the same operations into one scratch array
            # (the bracketing calls this a few hundred times per run)
            np.divide(lam, a, out=inv)
            np.maximum(inv, -1.0, out=inv)  # np.clip's result, without its dispatch
            np.minimum(inv, 1.0, out=inv)
            np.arcsin(inv, out=inv)
            if flip:
                inv[kstar] = np.pi - inv[kstar]
            return inv.sum() - s

        grid = np.linspace(-amin, amin, 2001)
        D0 = grid[:, None] / a[None, :]
        np.maximum(D0, -1.0, out=D0)
        np.minimum(D0, 1.0, out=D0)
        np.arcsin(D0, out=D0)
        for flip in (False, True):
            D = D0
            if flip:  # the other branch of the weakest link only
                D = D0.copy()
                D[:, kstar] = np.pi - D0[:, kstar]
            vals = D.sum(axis=1)
            vmin, vmax = vals.min(), vals.max()
            lo_m = int(np.floor((vmin - Phi) / (2 * np.pi))) - 1
            hi_m = int(np.ceil((vmax - Phi) / (2 * np.pi))) + 1
            # every winding's targets at once, in the order of the windings; one whose
            # target lies outside [vmin, vmax] has no sign change on the grid
            Ss = Phi + 2 * np.pi * np.arange(lo_m, hi_m + 1, dtype=np.int64)
            Ss = Ss[(Ss >= vmin) & (Ss <= vmax)]
            R = vals[None, :] - Ss[:, None]
            sg = np.sign(R)
            hits = sg[:, :-1] * sg[:, 1:] <= 0
            for w in np.flatnonzero(hits.any(axis=1)):
                S, r = Ss[w], R[w]
                for i in np.flatnonzero(hits[w]):
                    if r[i] == 0.0:
                        lam = float(grid[i])
                    elif r[i + 1] == 0.0:
                        lam = float(grid[i + 1])
                    else:
                        lam = brent_root(  # brentq's algorithm, without scipy.optimize
                            lambda x, f=flip, s=S: residual(x, f, s),
                            grid[i],
                            grid[i + 1],
                            xtol=1e-15,
                        )
                    d = deltas(lam, flip)
                    val = float((a * np.cos(d)).sum())
                    if best is None or val > best[0] + 1e-13:
                        best = (val, d)
        if best is None:  # unreachable in exact arithmetic; keep the principal guess
            best = (0.0, np.full(n, Phi / n))
    delta = best[1]
    gamma = np.empty(n + 1)
    gamma[0] = gamma0
    for k in range(1, n + 1):
        gamma[k] = gamma[k - 1] + ph[k - 1] - delta[k - 1]
    return gamma
