r"""Where eq. 7's forced generator changes happen (``changes="once"``).

The default puts them in the middle frame (:func:`switch_fixed`); with
``forced_at="objective"`` the solvers below choose by eq. 7's objective.


In the crossing-corrected variables :math:`J^k = I^k - C^k`
(:mod:`polarinterp.pipeline.crossings`) a field that changes continuously keeps
:math:`J` constant. The keyframes prescribe :math:`J^0 = I^0` and
:math:`J^n = I^n - C^n`; every cycle with :math:`F_c = J^n_c - J^0_c \ne 0` must change
somewhere, and the rule is that it changes **once**, by :math:`F_c`:
:math:`J^k = J^0 + F \circ s^k` with a switch indicator :math:`s^k_c \in \{0, 1\}`,
non-decreasing in ``k``, ``s^0 = 0``, ``s^n = 1``. The frame of each switch minimises
eq. 7's chain objective
:math:`\tfrac12 \sum_k (ΔJ^k - m^k)^⊤ Q (ΔJ^k - m^k)` (``Q``, ``m`` as in
:mod:`polarinterp.pipeline.generators`, ``m`` already shifted by the crossings).

* :func:`switch_dp` — exact: dynamic programming over the subsets of forced cycles that
  have switched (:math:`2^{d}` states for ``d`` forced cycles, transitions to
  supersets); beyond :data:`MAX_EXACT` forced cycles, coordinate descent over each
  cycle's switch frame. Among equal costs the switch nearest to ``t = 1/2`` wins.
* :func:`switch_greedy` — the paper's greedy rounding on the relaxed switch
  indicators (relax to ``[0, 1]``, fix the entry nearest to 0 or 1, propagate
  monotonicity, re-solve).
* :func:`switch_fixed` — every forced cycle switches at ``t = 1/2`` (ablation).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_EXACT", "switch_dp", "switch_fixed", "switch_greedy"]

#: Largest number of forced cycles solved by the exact subset DP (``4^d`` per frame).
MAX_EXACT = 8


def _forced(F: np.ndarray) -> np.ndarray:
    return np.flatnonzero(np.asarray(F) != 0)


def _tie_break(n: int, Q: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Tiny per-step penalty ``(n,)`` favouring switches near ``t = 1/2``."""
    scale = 1e-9 * (1.0 + float(np.max(np.abs(F) ** 2 * np.diag(Q), initial=0.0)))
    k = np.arange(1, n + 1)
    return scale * np.abs((k - 0.5) / n - 0.5)


def switch_fixed(times: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Switch every forced cycle at the first frame with ``t ≥ 1/2``.

    Parameters
    ----------
    times : (n+1,) float
    F : (d,) int

    Returns
    -------
    (n+1, d) float
        ``s^k``: 0/1, ``s^0 = 0``, ``s^n = 1`` on the forced cycles (0 elsewhere).
    """
    t = np.asarray(times, dtype=float)
    s = np.zeros((t.size, np.asarray(F).size))
    on = (t >= 0.5) | (np.arange(t.size) == t.size - 1)
    on[0] = False
    s[np.ix_(on, _forced(F))] = 1.0
    return s


def _chain_cost_s(Q: np.ndarray, m: np.ndarray, F: np.ndarray, s: np.ndarray) -> float:
    r = np.diff(s, axis=0) * F[None, :] - m
    return 0.5 * float(np.einsum("kd,de,ke->", r, Q, r))


def switch_dp(Q: np.ndarray, m: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The switch frames minimising the chain objective (exact up to :data:`MAX_EXACT`).

    Parameters
    ----------
    Q : (d, d) float
        Positive definite.
    m : (n, d) float
        Relaxed jumps of ``J`` per step (step ``k`` is frame ``k−1 → k``).
    F : (d,) int
        Forced change per cycle.

    Returns
    -------
    (n+1, d) float
        ``s^k`` (see :func:`switch_fixed`).
    """
    n, d = m.shape
    idx = _forced(F)
    s = np.zeros((n + 1, d))
    s[n, idx] = 1.0
    if idx.size == 0 or n == 1:
        return s
    if idx.size > MAX_EXACT:
        return _switch_descent(Q, m, np.asarray(F, dtype=float), idx)
    nd = idx.size
    S = np.arange(2**nd)
    X = ((S[:, None] >> np.arange(nd)[None, :]) & 1).astype(float)  # (2^nd, nd)
    Y = np.zeros((S.size, d))
    Y[:, idx] = X * np.asarray(F, dtype=float)[idx][None, :]
    YQ = Y @ Q
    cross = YQ @ Y.T
    q = np.diag(cross).copy()
    valid = (S[:, None] & ~S[None, :]) == 0  # S ⊆ S'
    new = X.sum(axis=1)[None, :] - X.sum(axis=1)[:, None]  # cycles switching
    pen = _tie_break(n, Q, np.asarray(F, dtype=float))
    full = S.size - 1
    cost = np.full(S.size, np.inf)
    cost[0] = 0.0
    back = np.zeros((n, S.size), dtype=np.int64)
    for k in range(n):
        lin = YQ @ m[k]
        step = 0.5 * (q[None, :] + q[:, None] - 2.0 * cross - 2.0 * lin[None, :]
                      + 2.0 * lin[:, None] + float(m[k] @ Q @ m[k]))
        tot = cost[:, None] + step + pen[k] * new
        tot[~valid] = np.inf
        if k == n - 1:
            tot[:, :full] = np.inf
        back[k] = np.argmin(tot, axis=0)
        cost = tot[back[k], S]
    state = full
    for k in range(n, 0, -1):
        s[k, idx] = X[state]
        state = int(back[k - 1, state])
    return s


def _switch_descent(Q: np.ndarray, m: np.ndarray, F: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Coordinate descent over each forced cycle's switch frame (many forced cycles)."""
    n, d = m.shape
    at = {int(c): max(1, (n + 1) // 2) for c in idx}  # first frame with s = 1
    pen = _tie_break(n, Q, F)

    def build(where: dict[int, int]) -> np.ndarray:
        s = np.zeros((n + 1, d))
        for c, k in where.items():
            s[k:, c] = 1.0
        return s

    best = _chain_cost_s(Q, m, F, build(at)) + sum(pen[k - 1] for k in at.values())
    for _sweep in range(20):
        improved = False
        for c in at:
            for k in range(1, n + 1):
                if k == at[c]:
                    continue
                trial = dict(at, **{c: k})
                val = _chain_cost_s(Q, m, F, build(trial)) + sum(pen[j - 1] for j in trial.values())
                if val < best - 1e-15 * max(1.0, abs(best)):
                    best, at, improved = val, trial, True
        if not improved:
            break
    return build(at)


def switch_greedy(Q: np.ndarray, m: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The paper's greedy rounding, on the relaxed switch indicators.

    Relax ``s`` to real values (the chain with ends 0 and 1), fix the free entry
    nearest to 0 or 1 to that value — and, to keep each cycle's switch single, every
    later frame of a cycle fixed to 1 and every earlier one fixed to 0 — re-solve,
    repeat.

    Parameters
    ----------
    Q, m, F
        As in :func:`switch_dp`.

    Returns
    -------
    (n+1, d) float
    """
    from polarinterp.pipeline.generators import _chain_solve

    n, d = m.shape
    idx = _forced(F)
    s = np.zeros((n + 1, d))
    s[n, idx] = 1.0
    if idx.size == 0 or n == 1:
        return s
    Fi = np.asarray(F, dtype=float)[idx]
    Fm = np.zeros((d, idx.size))
    Fm[idx, np.arange(idx.size)] = Fi
    Qs = Fm.T @ Q @ Fm
    mu = np.linalg.solve(Qs, Fm.T @ Q @ m.T).T  # (n, nd)
    fixed = np.zeros((n - 1, idx.size), dtype=bool)
    vals = np.zeros((n - 1, idx.size))
    one, zero = np.ones(idx.size), np.zeros(idx.size)
    while not fixed.all():
        x = _chain_solve(Qs, mu, zero, one, fixed, vals)
        dist = np.where(fixed, np.inf, np.minimum(np.abs(x), np.abs(1.0 - x)))
        k, c = np.unravel_index(int(np.argmin(dist)), dist.shape)
        v = 1.0 if abs(1.0 - x[k, c]) < abs(x[k, c]) else 0.0
        span = slice(k, None) if v == 1.0 else slice(0, k + 1)
        newly = ~fixed[span, c]
        vals[span, c] = np.where(newly, v, vals[span, c])
        fixed[span, c] = True
    s[1:n, idx] = vals
    return s
