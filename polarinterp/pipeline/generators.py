r"""Generator indices and harmonic coefficients per frame (§7, eq. 7).

With :math:`θ^k_{ex} = ⋆_1 d_0 ψ^k_v` from §6 and generator index numerators
:math:`I^k ∈ \mathbb{Z}^{2g}` (ends prescribed by the keyframes),

.. math::

    \min_{I^1..I^{n-1}} \tfrac12 \sum_{k=1}^{n} \|θ^k - θ^{k-1}\|^2,\qquad
    θ^k = θ^k_{ex} + H α^k,\quad
    P α^k = \frac{2π I^k}{N} - \bar K_c - G θ^k_{ex}.                       \tag{7}

Eliminating :math:`α`: :math:`θ^k = u^k + A I^k` with :math:`A = \frac{2π}{N} H P^{-1}`
(``|E|×2g``) and :math:`u^k = θ^k_{ex} - H P^{-1}(\bar K_c + Gθ^k_{ex})`; the objective
is, up to a constant, the chain
:math:`\tfrac12 \sum_k (δ^k - m^k)^⊤ Q (δ^k - m^k)` in the jumps
:math:`δ^k = I^k - I^{k-1}`, with :math:`Q = A^⊤A` and
:math:`m^k = -Q^{-1}A^⊤(u^k - u^{k-1})`.

Consistency with the singularities
----------------------------------
A singularity of index :math:`I` whose path crosses generator cycle ``c`` changes
:math:`I_c` by :math:`\pm I` in the same frame in every field that changes
continuously (:mod:`polarinterp.pipeline.crossings`). With the cumulative crossings
:math:`C^k` the solve runs in :math:`J^k = I^k - C^k` (``J^0 = I^0``,
``J^n = I^n - C^n``, jumps ``m^k - ΔC^k``) and returns :math:`I^k = J^k + C^k`.
``changes="once"`` (default) keeps :math:`J` constant except on the cycles the keyframes
force, :math:`F = J^n - J^0 \ne 0`, each of which changes exactly once, by
:math:`F_c`: by default (``forced_at="middle"``) all in the first frame with
:math:`t \ge 1/2`, or (``"objective"``) in the frame the method chooses for eq. 7
(:mod:`polarinterp.pipeline.generator_switch`). The middle is the default because the
choice by eq. 7's objective is not stable in ``n``: in the metric in which the polar
parts are orthogonal every frame costs the same, and what remains of eq. 7's
Euclidean objective is snapping noise.
``changes="free"`` solves eq. 7's integer program over all integers (the paper's
literal problem), which may split or toggle changes.

Methods
-------
``"greedy"`` (the paper)
    Solve the continuous relaxation, fix the free variable nearest to an integer to
    its rounding, re-solve, repeat (``"once"``: on the switch indicators).
``"dp"``
    ``"once"``: exact DP over the subsets of forced cycles already switched.
    ``"free"``: dynamic programming over the time chain: per frame the candidates are
    the integer points of the box ``[floor(x) − r, ceil(x) + r]`` around the relaxed
    solution ``x`` (``r = radius``), plus the greedy solution and the two end values;
    the DP is exact within the candidates, so it is never worse than greedy.
``"fixed"``
    The forced changes at ``t = 1/2`` (``"free"``: ``J^k = J^0`` for ``t_k < 1/2``,
    else ``J^n``) (ablation).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from polarinterp.errors import InputError, SolverError
from polarinterp.mesh import TriMesh

__all__ = ["GeneratorResult", "exact_connections", "interpolate_generators"]

TWO_PI = 2.0 * np.pi


@dataclass
class GeneratorResult:
    """Generator indices and harmonic coefficients per frame.

    Attributes
    ----------
    indices : (n+1, 2g) int64
        Generator index numerators ``I^k``.
    alpha : (n+1, 2g) float
        Harmonic coefficients ``α^k``.
    objective : float
        ``½ Σ_k ‖θ^k − θ^{k−1}‖²`` of the chosen integers.
    relaxed_objective : float
        The same for the continuous relaxation (a lower bound).
    method : str
    crossings : (n+1, 2g) int64
        The crossings ``C^k`` the indices follow (zeros when none were given).
    forced : list of dict
        ``{"frame", "cycle", "amount"}`` of every change of ``I^k − C^k``
        (:func:`polarinterp.pipeline.crossings.forced_changes`, frames of the segment).
    """

    indices: np.ndarray
    alpha: np.ndarray
    objective: float
    relaxed_objective: float
    method: str
    crossings: np.ndarray | None = None
    forced: list[dict[str, int]] = field(default_factory=list)


def _chain_solve(
    Q: np.ndarray,
    m: np.ndarray,
    x0: np.ndarray,
    xn: np.ndarray,
    fixed: np.ndarray,
    vals: np.ndarray,
) -> np.ndarray:
    """Minimise ``Σ_k (x_k − x_{k−1} − m_k)ᵀ Q (…)`` over the free entries.

    ``m`` is ``(n, d)`` (jump k = 1..n), ``fixed``/``vals`` are ``(n−1, d)``; returns
    ``(n−1, d)``. The Hessian ``L_t ⊗ Q`` (``L_t`` the second difference with fixed
    ends) is block tridiagonal and positive definite; so is its free–free block, whose
    bandwidth is at most ``2d − 1`` in time-major order: one banded Cholesky solve,
    ``O(n d³)`` instead of a dense ``O((n d)³)``.
    """
    import scipy.linalg as sla
    import scipy.sparse as sp

    n, d = m.shape
    k = n - 1
    Lt = sp.diags([-np.ones(k - 1), 2.0 * np.ones(k), -np.ones(k - 1)], [-1, 0, 1])
    H = sp.kron(Lt, sp.csr_matrix(Q), format="csr")
    rhs = ((m[:-1] - m[1:]) @ Q.T).copy()  # Q (m_k − m_{k+1})
    rhs[0] += Q @ x0
    rhs[-1] += Q @ xn
    rhs = rhs.ravel()
    fx = fixed.ravel()
    x = vals.ravel().astype(float).copy()
    free = ~fx
    if free.any():
        fi = np.flatnonzero(free)
        A = H[fi][:, fi].tocoo()
        b = rhs[fi] - H[fi][:, np.flatnonzero(fx)] @ x[fx]
        low = A.row >= A.col
        r, c, v = A.row[low], A.col[low], A.data[low]
        bw = int((r - c).max(initial=0))
        ab = np.zeros((bw + 1, fi.size))
        ab[r - c, c] = v
        try:
            x[fi] = sla.solveh_banded(ab, b, lower=True)
        except np.linalg.LinAlgError as exc:
            raise SolverError(
                "generator_solver: the eq. 7 chain Hessian is not positive definite "
                "(degenerate harmonic basis?)"
            ) from exc
    return x.reshape(k, d)


def _chain_cost(Q: np.ndarray, m: np.ndarray, seq: np.ndarray) -> float:
    """``½ Σ_k (δ_k − m_k)ᵀ Q (δ_k − m_k)`` for a full sequence ``(n+1, d)``."""
    r = np.diff(seq, axis=0) - m
    return 0.5 * float(np.einsum("kd,de,ke->", r, Q, r))


def exact_connections(mesh: TriMesh, psi_v: np.ndarray) -> np.ndarray:
    r"""``θ_exact^k = ⋆1 d0 ψ^k_v`` on interior edges (0 on boundary edges), ``(n+1, |E|)``."""
    theta = (mesh.star1[:, None] * (mesh.d0 @ np.asarray(psi_v, dtype=float).T)).T
    theta[:, ~mesh.interior_edges] = 0.0
    return theta


def interpolate_generators(
    mesh: TriMesh,
    N: int,
    psi_v: np.ndarray | None,
    I0: np.ndarray,
    I1: np.ndarray,
    *,
    method: Literal["greedy", "dp", "fixed"] = "greedy",
    theta_exact: np.ndarray | None = None,
    radius: int = 0,
    max_candidates: int = 4096,
    crossings: np.ndarray | None = None,
    changes: Literal["once", "free"] = "once",
    forced_at: Literal["middle", "objective"] = "middle",
) -> GeneratorResult:
    """Generator indices ``I^k`` and coefficients ``α^k`` of every frame (§7).

    Parameters
    ----------
    mesh : TriMesh
    N : int
    psi_v : (n+1, |V|) float or None
        Potentials from §6 (ignored when ``theta_exact`` is given).
    I0, I1 : (2g,) int
        Keyframe generator index numerators.
    method : {"greedy", "dp", "fixed"}
    radius : int
        Extra integers on each side of the relaxed solution's floor/ceil (``"dp"``,
        ``changes="free"``).
    max_candidates : int
        Cap on the box candidates per frame (``"dp"``, ``changes="free"``; beyond it
        only the roundings of each component to its nearest integer, greedy and the
        ends are used).
    theta_exact : (n+1, |E|) float, optional
        ``⋆1 d0 ψ^k_v`` per frame, instead of ``psi_v``.
    crossings : (n+1, 2g) int, optional
        Cumulative generator crossings ``C^k`` of the singularities
        (:func:`polarinterp.pipeline.crossings.generator_crossings`, ``C^0 = 0``);
        default: none cross.
    changes : {"once", "free"}
        ``"once"``: ``I^k − C^k`` is constant except that every cycle the keyframes
        force changes once (module notes); ``"free"``: any integers.
    forced_at : {"middle", "objective"}
        ``changes="once"``: the forced changes happen in the first frame with
        ``t ≥ 1/2`` (stable in ``n``), or where eq. 7's objective puts them (``dp``:
        exactly, ``greedy``: by rounding; ``fixed`` always uses the middle).

    Returns
    -------
    GeneratorResult

    Raises
    ------
    InputError
        Unknown method or ``changes``, ``crossings`` of the wrong shape or not 0 at
        frame 0, neither ``psi_v`` nor ``theta_exact``.
    """
    from polarinterp.pipeline.crossings import forced_changes

    if method not in ("greedy", "dp", "fixed"):
        raise InputError(f"unknown generator solver {method!r} (choose greedy, dp, fixed)")
    if changes not in ("once", "free"):
        raise InputError(f"unknown generator changes rule {changes!r} (choose once, free)")
    if forced_at not in ("middle", "objective"):
        raise InputError(f"unknown forced_at {forced_at!r} (choose middle, objective)")
    if theta_exact is None:
        if psi_v is None:
            raise InputError("interpolate_generators needs psi_v or theta_exact")
        theta_ex = exact_connections(mesh, psi_v)
    else:
        theta_ex = np.asarray(theta_exact, dtype=float)
    n = theta_ex.shape[0] - 1
    ng = 2 * mesh.genus
    I0 = np.asarray(I0, dtype=np.int64).reshape(ng)
    I1 = np.asarray(I1, dtype=np.int64).reshape(ng)
    C = _check_crossings(crossings, n, ng)
    if ng == 0:
        z = np.zeros((n + 1, 0))
        return GeneratorResult(z.astype(np.int64), z, 0.0, 0.0, method, C)
    Hm = mesh.harmonic
    P = mesh.period_matrix
    Pinv = np.linalg.inv(P)
    theta_ex = theta_ex.copy()
    theta_ex[:, ~mesh.interior_edges] = 0.0
    g = mesh.generator_defect[None, :] + (mesh.generators @ theta_ex.T).T  # (n+1, 2g)
    u = theta_ex - (Hm @ (Pinv @ g.T)).T
    A = (TWO_PI / N) * (Hm @ Pinv)
    Q = A.T @ A
    du = np.diff(u, axis=0)  # (n, |E|)
    m = -np.linalg.solve(Q, A.T @ du.T).T  # (n, 2g)
    const = 0.5 * float(((du + m @ A.T) ** 2).sum())
    # crossing-corrected variables J = I − C: the same chain with jumps m − ΔC
    mJ = m - np.diff(C, axis=0)
    J0, Jn = I0.astype(float), (I1 - C[n]).astype(float)

    seq = np.empty((n + 1, ng))
    seq[0], seq[n] = J0, Jn
    relaxed = seq.copy()
    if n >= 2:
        nofix = np.zeros((n - 1, ng), dtype=bool)
        relaxed[1:n] = _chain_solve(Q, mJ, J0, Jn, nofix, np.zeros((n - 1, ng)))
    relaxed_obj = const + _chain_cost(Q, mJ, relaxed)

    if n < 2:
        pass
    elif changes == "once":
        rule = "fixed" if forced_at == "middle" else method
        seq = J0[None, :] + (Jn - J0)[None, :] * _switches(rule, Q, mJ, Jn - J0, n)
    elif method == "fixed":
        for k in range(1, n):
            seq[k] = J0 if k / n < 0.5 else Jn
    else:
        greedy = _greedy(Q, mJ, J0, Jn)
        seq[1:n] = greedy
        if method == "dp":
            seq[1:n] = _dp(Q, mJ, J0, Jn, relaxed[1:n], greedy, radius, max_candidates)
    J = np.rint(seq).astype(np.int64)
    obj = const + _chain_cost(Q, mJ, J.astype(float))
    indices = J + C
    alpha = (Pinv @ (TWO_PI * indices.T / N - g.T)).T
    return GeneratorResult(
        indices, alpha, obj, relaxed_obj, method, C, forced_changes(indices, C)
    )


def _check_crossings(crossings: np.ndarray | None, n: int, ng: int) -> np.ndarray:
    """``crossings`` as ``(n+1, 2g)`` int64 (zeros when ``None``)."""
    if crossings is None:
        return np.zeros((n + 1, ng), dtype=np.int64)
    C = np.asarray(crossings)
    if C.shape != (n + 1, ng) or (C.size and not np.array_equal(C, np.rint(C))):
        raise InputError(
            f"generator crossings must be an integer array of shape {(n + 1, ng)}, "
            f"got {C.shape}"
        )
    C = np.rint(C).astype(np.int64)
    if C.size and np.any(C[0] != 0):
        raise InputError("generator crossings must be 0 at frame 0 (they are cumulative)")
    return C


def _switches(method: str, Q: np.ndarray, mJ: np.ndarray, F: np.ndarray, n: int) -> np.ndarray:
    """Switch indicators ``s^k`` (n+1, 2g) of the forced changes (``changes="once"``)."""
    from polarinterp.pipeline.generator_switch import switch_dp, switch_fixed, switch_greedy

    Fi = np.rint(F).astype(np.int64)
    if method == "fixed":
        return switch_fixed(np.arange(n + 1) / n, Fi)
    if method == "dp":
        return switch_dp(Q, mJ, Fi)
    return switch_greedy(Q, mJ, Fi)


def _greedy(Q: np.ndarray, m: np.ndarray, I0: np.ndarray, I1: np.ndarray) -> np.ndarray:
    n, d = m.shape
    fixed = np.zeros((n - 1, d), dtype=bool)
    vals = np.zeros((n - 1, d))
    while not fixed.all():
        x = _chain_solve(Q, m, I0, I1, fixed, vals)
        dist = np.where(fixed, np.inf, np.abs(x - np.rint(x)))
        k, c = np.unravel_index(int(np.argmin(dist)), dist.shape)
        fixed[k, c] = True
        vals[k, c] = np.rint(x[k, c])
    return vals


def _dp(
    Q: np.ndarray,
    m: np.ndarray,
    I0: np.ndarray,
    I1: np.ndarray,
    relaxed: np.ndarray,
    greedy: np.ndarray,
    radius: int,
    max_candidates: int,
) -> np.ndarray:
    n, d = m.shape
    cands: list[np.ndarray] = [I0[None, :].astype(float)]
    for k in range(n - 1):
        x = relaxed[k]
        ranges = [np.arange(np.floor(xi) - radius, np.ceil(xi) + radius + 1) for xi in x]
        size = int(np.prod([r.size for r in ranges]))
        extra = [greedy[k], I0, I1, np.rint(x)]
        if size <= max_candidates:
            box = np.array(list(itertools.product(*ranges)), dtype=float).reshape(-1, d)
        else:
            box = np.zeros((0, d))
        c = np.unique(np.vstack([box, np.array(extra, dtype=float)]), axis=0)
        cands.append(c)
    cands.append(I1[None, :].astype(float))
    # forward pass: cost[j] of reaching candidate j of frame k
    cost = np.zeros(1)
    back: list[np.ndarray] = []
    for k in range(1, n + 1):
        prev, cur = cands[k - 1], cands[k]
        r = cur[None, :, :] - prev[:, None, :] - m[k - 1][None, None, :]  # (p, c, d)
        step = 0.5 * np.einsum("pcd,de,pce->pc", r, Q, r)
        tot = cost[:, None] + step
        arg = np.argmin(tot, axis=0)
        back.append(arg)
        cost = tot[arg, np.arange(cur.shape[0])]
    j = 0
    out = np.empty((n + 1, d))
    for k in range(n, 0, -1):
        out[k] = cands[k][j]
        j = int(back[k - 1][j])
    return out[1:n]
