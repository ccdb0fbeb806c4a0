r"""Generator solvers (§7, eq. 7): ``dp`` (exact chain DP), ``greedy`` (the paper), ``fixed``.

Genus 0: empty ``(n+1, 0)`` arrays. With :math:`θ^k_{ex} = ⋆_1 d_0 ψ^k_v` from §6 and
generator index numerators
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

Implementations
---------------
``"greedy"`` (the paper; capability ``heuristic``)
    Solve the continuous relaxation, fix the free variable nearest to an integer to
    its rounding, re-solve, repeat.
``"dp"`` (an improvement over the paper)
    Dynamic programming over the time chain: per frame the candidates are the integer
    points of the box ``[floor(x) − r, ceil(x) + r]`` around the relaxed solution
    ``x`` (``r = radius``), plus the greedy solution and the two end values; the DP
    is exact within the candidates, so it is never worse than greedy.
``"fixed"``
    ``I^k = I^0`` for ``t_k < 1/2``, else ``I^n`` (ablation; capability ``heuristic``).

Status. The relaxed objective :math:`f^*` is a lower bound. Every solver reports
``optimal`` when its objective equals it (to ``1e-9`` relative). ``dp`` also proves
optimality by a box argument: the objective is :math:`f^* + ½ (x-x^*)^⊤ H (x-x^*)` with
the Hessian :math:`H = L_t ⊗ Q` (:math:`L_t` the fixed-end second difference in time,
smallest eigenvalue :math:`2 - 2\cos(π/n)`), and an integer sequence outside the
candidate box is at :math:`\|x - x^*\|_∞ ≥ r + 1` from the relaxed one, so it costs at
least :math:`f^* + ½ λ_{min}(H) (r+1)^2`; when the DP's optimum over the box (whole, for
every frame) is not above that, it is the global optimum. Otherwise the status is
``feasible``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.errors import SolverError
from polarinterp.mesh import TriMesh
from polarinterp.stages.generator_solver import (
    GeneratorProblem,
    GeneratorSequence,
    GeneratorSolver,
)

__all__ = [
    "DPGeneratorSolver",
    "DPOptions",
    "FixedGeneratorSolver",
    "GreedyGeneratorSolver",
    "chain_terms",
]

TWO_PI = 2.0 * np.pi


class DPOptions(BaseModel):
    """Options of ``dp``.

    Attributes
    ----------
    radius : int, default 0
        Extra integers on each side of the relaxed solution's floor/ceil per frame.
    max_candidates : int, default 4096
        Cap on the box candidates per frame (beyond it: roundings, greedy and ends).
    """

    model_config = ConfigDict(extra="forbid")

    radius: int = Field(default=0, ge=0)
    max_candidates: int = Field(default=4096, ge=1)


class DPGeneratorSolver(GeneratorSolver):
    """Exact dynamic program over the time chain (within candidate roundings)."""

    name: ClassVar[str] = "dp"
    Options: ClassVar[type[BaseModel]] = DPOptions
    options: DPOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices and harmonic coefficients (see
        :class:`~polarinterp.stages.GeneratorSolver`)."""
        problem.validate(mesh)
        if mesh.genus == 0:
            return _genus0(problem)
        ch = chain_terms(mesh, problem)
        if ch.n < 2:
            return ch.result(problem.N, np.zeros((0, ch.m.shape[1])))
        greedy = _greedy(ch.Q, ch.m, ch.I0, ch.I1)
        best, whole_box = _dp(
            ch.Q,
            ch.m,
            ch.I0,
            ch.I1,
            ch.relaxed[1:-1],
            greedy,
            self.options.radius,
            self.options.max_candidates,
        )
        bound = ch.box_bound(self.options.radius) if whole_box else None
        return ch.result(problem.N, best, proven_below=bound)


class GreedyGeneratorSolver(GeneratorSolver):
    """Greedy rounding of the relaxation (the paper, §7)."""

    name: ClassVar[str] = "greedy"
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "heuristic"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices by greedy rounding."""
        problem.validate(mesh)
        if mesh.genus == 0:
            return _genus0(problem)
        ch = chain_terms(mesh, problem)
        if ch.n < 2:
            return ch.result(problem.N, np.zeros((0, ch.m.shape[1])))
        return ch.result(problem.N, _greedy(ch.Q, ch.m, ch.I0, ch.I1))


class FixedGeneratorSolver(GeneratorSolver):
    """Keep the start indices before t = 1/2 and the end indices after (ablation)."""

    name: ClassVar[str] = "fixed"
    capabilities: ClassVar[frozenset[str]] = frozenset({"heuristic"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """End indices held (switch at t = 1/2)."""
        problem.validate(mesh)
        if mesh.genus == 0:
            return _genus0(problem)
        ch = chain_terms(mesh, problem)
        n = ch.n
        inner = np.array([ch.I0 if k / n < 0.5 else ch.I1 for k in range(1, n)], dtype=float)
        return ch.result(problem.N, inner.reshape(max(n - 1, 0), ch.m.shape[1]))


@dataclass(frozen=True)
class _Chain:
    """Eq. 7 with ``α`` eliminated: ``½ Σ_k (δ^k − m^k)ᵀ Q (δ^k − m^k) + const``."""

    Q: np.ndarray  # (2g, 2g)
    m: np.ndarray  # (n, 2g)
    const: float
    g: np.ndarray  # (n+1, 2g): K̄_c + G θ_ex^k
    Pinv: np.ndarray  # (2g, 2g)
    I0: np.ndarray  # (2g,)
    I1: np.ndarray  # (2g,)

    @property
    def n(self) -> int:
        return int(self.m.shape[0])

    @cached_property
    def relaxed(self) -> np.ndarray:
        """The continuous relaxation's sequence ``(n+1, 2g)`` (ends fixed)."""
        n, d = self.m.shape
        seq = np.empty((n + 1, d))
        seq[0], seq[n] = self.I0, self.I1
        if n >= 2:
            nofix = np.zeros((n - 1, d), dtype=bool)
            seq[1:n] = _chain_solve(self.Q, self.m, self.I0, self.I1, nofix, np.zeros((n - 1, d)))
        return seq

    def box_bound(self, radius: int) -> float:
        """Least objective of any integer sequence outside the DP's candidate box.

        ``f* + ½ λ_min(L_t ⊗ Q) (radius + 1)²`` (module notes; ``f*`` the relaxed
        objective), ``inf`` when there is no interior frame.
        """
        n = self.n
        if n < 2:
            return float("inf")
        lam_t = 2.0 - 2.0 * np.cos(np.pi / n)
        lam_q = float(np.linalg.eigvalsh(self.Q)[0])
        relaxed = self.const + _chain_cost(self.Q, self.m, self.relaxed)
        return relaxed + 0.5 * lam_t * max(lam_q, 0.0) * (radius + 1) ** 2

    def result(
        self, N: int, inner: np.ndarray, *, proven_below: float | None = None
    ) -> GeneratorSequence:
        """The stage result for the integer frames ``inner`` ``(n−1, 2g)``.

        ``status`` is ``optimal`` when the objective equals the relaxed one, or is at
        most ``proven_below`` (a bound no other integer sequence beats, from the caller's
        own search), else ``feasible``.
        """
        n = self.n
        seq = np.empty((n + 1, self.m.shape[1]))
        seq[0], seq[n] = self.I0, self.I1
        seq[1:n] = inner
        seq = np.rint(seq).astype(np.int64)
        alpha = (self.Pinv @ (TWO_PI * seq.T / N - self.g.T)).T
        objective = self.const + _chain_cost(self.Q, self.m, seq.astype(float))
        relaxed = self.const + _chain_cost(self.Q, self.m, self.relaxed)
        slack = 1e-9 * max(1.0, abs(relaxed))
        proven = objective <= relaxed + slack or (
            proven_below is not None and objective <= proven_below + slack
        )
        return GeneratorSequence(
            alpha=alpha,
            indices=seq,
            objective=objective,
            relaxed_objective=relaxed,
            status="optimal" if proven else "feasible",
        )


def chain_terms(mesh: TriMesh, problem: GeneratorProblem) -> _Chain:
    """Eliminate ``α`` from eq. 7 (module notes): ``Q``, ``m`` and the constant.

    Parameters
    ----------
    mesh : TriMesh
        Genus ≥ 1 (``mesh.harmonic``, ``mesh.period_matrix``, ``mesh.generators``).
    problem : GeneratorProblem

    Returns
    -------
    _Chain
    """
    N = problem.N
    theta_ex = np.array(problem.theta_exact, dtype=float, copy=True)
    ng = 2 * mesh.genus
    I0 = np.asarray(problem.indices_start, dtype=np.int64).reshape(ng)
    I1 = np.asarray(problem.indices_end, dtype=np.int64).reshape(ng)
    Hm = mesh.harmonic
    Pinv = np.linalg.inv(mesh.period_matrix)
    theta_ex[:, ~mesh.interior_edges] = 0.0
    g = mesh.generator_defect[None, :] + (mesh.generators @ theta_ex.T).T  # (n+1, 2g)
    u = theta_ex - (Hm @ (Pinv @ g.T)).T
    A = (TWO_PI / N) * (Hm @ Pinv)
    Q = A.T @ A
    du = np.diff(u, axis=0)  # (n, |E|)
    m = -np.linalg.solve(Q, A.T @ du.T).T  # (n, 2g)
    const = 0.5 * float(((du + m @ A.T) ** 2).sum())
    return _Chain(Q=Q, m=m, const=const, g=g, Pinv=Pinv, I0=I0, I1=I1)


def _genus0(problem: GeneratorProblem) -> GeneratorSequence:
    n = np.asarray(problem.theta_exact).shape[0] - 1
    z = np.zeros((n + 1, 0))
    return GeneratorSequence(
        alpha=z, indices=z.astype(np.int64), objective=0.0, relaxed_objective=0.0,
        status="optimal",
    )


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
) -> tuple[np.ndarray, bool]:
    """The DP's best interior frames ``(n−1, d)`` and whether every frame's whole box was
    among its candidates (the condition of the optimality proof)."""
    n, d = m.shape
    whole_box = True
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
            whole_box = False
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
    return out[1:n], whole_box
