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
    its rounding, re-solve, repeat (``changes: once``: on the switch indicators).
``"dp"`` (an improvement over the paper)
    ``changes: once``: exact DP over the subsets of forced cycles already switched.
    ``changes: free``: dynamic programming over the time chain: per frame the
    candidates are the integer points of the box ``[floor(x) − r, ceil(x) + r]``
    around the relaxed solution ``x`` (``r = radius``), plus the greedy solution and
    the two end values; the DP is exact within the candidates, so it is never worse
    than greedy.
``"fixed"``
    The forced changes at ``t = 1/2`` (``changes: free``: ``J^k = J^0`` for
    ``t_k < 1/2``, else ``J^n``) (ablation; capability ``heuristic``).

Status. The relaxed objective :math:`f^*` of eq. 7 (free integers) is a lower bound.
Every solver reports ``optimal`` when its objective equals it (to ``1e-9`` relative).
``dp`` also proves optimality by a box argument: the objective is
:math:`f^* + ½ (x-x^*)^⊤ H (x-x^*)` with the Hessian :math:`H = L_t ⊗ Q` (:math:`L_t` the
fixed-end second difference in time, smallest eigenvalue :math:`2 - 2\cos(π/n)`), and an
integer sequence outside the candidate box is at :math:`\|x - x^*\|_∞ ≥ r + 1` from the
relaxed one, so it costs at least :math:`f^* + ½ λ_{min}(H) (r+1)^2`; when the DP's
optimum over the box (whole, for every frame) is not above that, it is the global optimum.
Otherwise the status is ``feasible``. Under ``changes: once`` the switch rule is a
restriction of eq. 7, so its answer is ``optimal`` only when it reaches :math:`f^*`.

Consistency with the singularities
----------------------------------
A singularity of index :math:`I` whose path crosses generator cycle ``c`` changes
:math:`I_c` by :math:`\pm I` in the same frame in every field that changes
continuously (:mod:`polarinterp.numerics.crossings`). With the cumulative crossings
:math:`C^k` (``GeneratorProblem.crossings``) every solver runs in
:math:`J^k = I^k - C^k` (``J^0 = I^0``, ``J^n = I^n - C^n``, jumps ``m^k - ΔC^k``; the
objective is the same) and returns :math:`I^k = J^k + C^k`. Option ``changes``:

``"once"`` (default)
    :math:`J` stays constant except on the cycles the keyframes force,
    :math:`F = J^n - J^0 \ne 0`, each of which changes exactly once, by :math:`F_c`:
    :math:`J^k = J^0 + F \circ s^k` with a switch indicator :math:`s^k_c \in \{0, 1\}`,
    non-decreasing in ``k``. By default (``forced_at: middle``) every forced cycle
    switches in the first frame with :math:`t \ge 1/2` (:func:`switch_fixed`); with
    ``forced_at: objective`` the solver chooses the frames by eq. 7's objective:
    ``dp`` exactly (:func:`switch_dp`, a DP over the subsets of switched cycles),
    ``greedy`` by the paper's rounding on the relaxed indicators (:func:`switch_greedy`).
    The middle is the default because the choice by eq. 7's objective is not stable in
    ``n``: in the metric in which the polar parts are orthogonal every frame costs the
    same, and what remains of eq. 7's Euclidean objective is snapping noise.
``"free"``
    Eq. 7's integer program over all integers (the paper's literal problem), which may
    split or toggle changes; the methods above.

One concept — eq. 7, its chain with ``α`` eliminated, and the integer solvers over it
(free integers, or the once-per-cycle switches) — hence one module longer than most:
every solver shares :func:`chain_terms`, :func:`_chain_solve` and the switch rules.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.errors import SolverError
from polarinterp.mesh import TriMesh
from polarinterp.numerics.rows import column_blocks, rows_product
from polarinterp.stages.generator_solver import (
    GeneratorProblem,
    GeneratorSequence,
    GeneratorSolver,
)

__all__ = [
    "MAX_EXACT",
    "ChangesOptions",
    "DPGeneratorSolver",
    "DPOptions",
    "FixedGeneratorSolver",
    "GeneratorOptions",
    "GreedyGeneratorSolver",
    "chain_terms",
    "switch_dp",
    "switch_fixed",
    "switch_greedy",
]

TWO_PI = 2.0 * np.pi
#: Largest number of forced cycles solved by the exact subset DP (``4^d`` per frame).
MAX_EXACT = 8


class ChangesOptions(BaseModel):
    """Options of ``fixed`` (and, with more, of ``greedy`` and ``dp``).

    Attributes
    ----------
    changes : {"once", "free"}, default "once"
        ``once``: the generator indices follow the singularities' crossings of the
        cycles, and a cycle whose keyframe indices differ by more than its crossings
        changes once (module notes, ``docs/continuity.md``); ``free``: eq. 7's integers
        unconstrained (the paper).
    """

    model_config = ConfigDict(extra="forbid")

    changes: Literal["once", "free"] = "once"


class GeneratorOptions(ChangesOptions):
    """Options of ``greedy`` (and, with more, of ``dp``).

    Attributes
    ----------
    changes : {"once", "free"}, default "once"
        See :class:`ChangesOptions`.
    forced_at : {"middle", "objective"}, default "middle"
        ``changes: once``: the forced changes happen in the first frame with
        ``t ≥ 1/2`` (stable in the number of frames), or where eq. 7's objective puts
        them (``dp`` exactly, ``greedy`` by rounding). ``fixed`` has no such option: it
        always uses the middle.
    """

    forced_at: Literal["middle", "objective"] = "middle"


class DPOptions(GeneratorOptions):
    """Options of ``dp``.

    Attributes
    ----------
    changes, forced_at
        See :class:`GeneratorOptions`.
    radius : int, default 0
        ``changes: free``: extra integers on each side of the relaxed solution's
        floor/ceil per frame.
    max_candidates : int, default 4096
        ``changes: free``: cap on the box candidates per frame (beyond it: roundings,
        greedy and ends).
    """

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
        ch = _prelude(mesh, problem, self.options, "dp")
        if not isinstance(ch, _Chain):
            return ch
        o = self.options
        greedy = _greedy(ch.Q, ch.m, ch.J0, ch.J1)
        best, whole_box = _dp(
            ch.Q,
            ch.m,
            ch.J0,
            ch.J1,
            ch.relaxed[1:-1],
            greedy,
            o.radius,
            o.max_candidates,
        )
        bound = ch.box_bound(o.radius) if whole_box else None
        return ch.result(problem.N, best, proven_below=bound)


class GreedyGeneratorSolver(GeneratorSolver):
    """Greedy rounding of the relaxation (the paper, §7)."""

    name: ClassVar[str] = "greedy"
    Options: ClassVar[type[BaseModel]] = GeneratorOptions
    options: GeneratorOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "heuristic"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Integer generator indices by greedy rounding."""
        ch = _prelude(mesh, problem, self.options, "greedy")
        if not isinstance(ch, _Chain):
            return ch
        return ch.result(problem.N, _greedy(ch.Q, ch.m, ch.J0, ch.J1))


class FixedGeneratorSolver(GeneratorSolver):
    """Forced changes at t = 1/2 (``free``: start indices before, end indices after; ablation)."""

    name: ClassVar[str] = "fixed"
    Options: ClassVar[type[BaseModel]] = ChangesOptions
    options: ChangesOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"heuristic"})

    def solve(self, mesh: TriMesh, problem: GeneratorProblem) -> GeneratorSequence:
        """Generator indices that follow the crossings, forced changes at t = 1/2."""
        problem.validate(mesh)
        if mesh.genus == 0:
            return _genus0(problem)
        ch = chain_terms(mesh, problem)
        n = ch.n
        if n >= 2 and self.options.changes == "once":
            return ch.result(problem.N, ch.once("fixed"))
        inner = np.array([ch.J0 if k / n < 0.5 else ch.J1 for k in range(1, n)], dtype=float)
        return ch.result(problem.N, inner.reshape(max(n - 1, 0), ch.m.shape[1]))


@dataclass(frozen=True)
class _Chain:
    """Eq. 7 with ``α`` eliminated, in ``J = I − C``: ``½ Σ_k (ΔJ^k − m^k)ᵀ Q (…) + const``."""

    Q: np.ndarray  # (2g, 2g)
    m: np.ndarray  # (n, 2g): relaxed jumps of J (eq. 7's jumps minus the crossings')
    const: float
    g: np.ndarray  # (n+1, 2g): K̄_c + G θ_ex^k
    Pinv: np.ndarray  # (2g, 2g)
    J0: np.ndarray  # (2g,): I^0
    J1: np.ndarray  # (2g,): I^n − C^n
    C: np.ndarray  # (n+1, 2g) int64: the crossings (zeros without)

    @property
    def n(self) -> int:
        return int(self.m.shape[0])

    @cached_property
    def relaxed(self) -> np.ndarray:
        """The continuous relaxation's sequence ``J`` ``(n+1, 2g)`` (ends fixed)."""
        n, d = self.m.shape
        seq = np.empty((n + 1, d))
        seq[0], seq[n] = self.J0, self.J1
        if n >= 2:
            nofix = np.zeros((n - 1, d), dtype=bool)
            seq[1:n] = _chain_solve(self.Q, self.m, self.J0, self.J1, nofix, np.zeros((n - 1, d)))
        return seq

    def once(self, rule: str) -> np.ndarray:
        """``J`` of the frames ``1..n−1`` under ``changes: once`` (forced cycles switch once).

        ``rule``: ``"fixed"`` (the middle, :func:`switch_fixed`), ``"dp"``
        (:func:`switch_dp`) or ``"greedy"`` (:func:`switch_greedy`).
        """
        n = self.n
        F = np.rint(self.J1 - self.J0).astype(np.int64)
        if rule == "fixed":
            s = switch_fixed(np.arange(n + 1) / n, F)
        elif rule == "dp":
            s = switch_dp(self.Q, self.m, F)
        else:
            s = switch_greedy(self.Q, self.m, F)
        return (self.J0[None, :] + F[None, :] * s)[1:n]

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
        """The stage result for the integer ``J`` of the frames ``inner`` ``(n−1, 2g)``.

        ``status`` is ``optimal`` when the objective equals the relaxed one, or is at
        most ``proven_below`` (a bound no other integer sequence beats, from the caller's
        own search), else ``feasible``.
        """
        n = self.n
        seq = np.empty((n + 1, self.m.shape[1]))
        seq[0], seq[n] = self.J0, self.J1
        seq[1:n] = inner
        J = np.rint(seq).astype(np.int64)
        indices = J + self.C
        alpha = (self.Pinv @ (TWO_PI * indices.T / N - self.g.T)).T
        objective = self.const + _chain_cost(self.Q, self.m, J.astype(float))
        relaxed = self.const + _chain_cost(self.Q, self.m, self.relaxed)
        slack = 1e-9 * max(1.0, abs(relaxed))
        proven = objective <= relaxed + slack or (
            proven_below is not None and objective <= proven_below + slack
        )
        return GeneratorSequence(
            alpha=alpha,
            indices=indices,
            objective=objective,
            relaxed_objective=relaxed,
            status="optimal" if proven else "feasible",
        )


def chain_terms(mesh: TriMesh, problem: GeneratorProblem) -> _Chain:
    """Eliminate ``α`` from eq. 7 (module notes): ``Q``, ``m`` and the constant, in ``J``.

    Parameters
    ----------
    mesh : TriMesh
        Genus ≥ 1 (``mesh.harmonic``, ``mesh.period_matrix``, ``mesh.generators``).
    problem : GeneratorProblem
        With ``crossings`` ``C^k`` the chain is in ``J = I − C`` (``None``: ``C = 0``).

    Returns
    -------
    _Chain
    """
    from polarinterp.stages.frames import frame_blocks

    N = problem.N
    n = len(problem.theta_exact) - 1
    ng = 2 * mesh.genus
    I0 = np.asarray(problem.indices_start, dtype=np.int64).reshape(ng)
    I1 = np.asarray(problem.indices_end, dtype=np.int64).reshape(ng)
    C = (
        np.zeros((n + 1, ng), dtype=np.int64)
        if problem.crossings is None
        else np.rint(np.asarray(problem.crossings)).astype(np.int64).reshape(n + 1, ng)
    )
    Hm = mesh.harmonic
    Pinv = np.linalg.inv(mesh.period_matrix)
    A = (TWO_PI / N) * (Hm @ Pinv)
    Q = A.T @ A
    # frame blocks of θ_ex (one block, all frames, unless the runner streams them): only
    # (n+1, 2g) and (n, 2g) arrays outlive a block; u's last row links to the next block
    g = np.empty((n + 1, ng))
    m = np.empty((n, ng))
    const = 0.0
    u_prev = None
    closed = bool(mesh.interior_edges.all())  # nothing to zero: θ_ex read, not copied
    Gen = mesh.generators
    for k0, k1 in frame_blocks(problem.theta_exact):
        if closed:
            theta_ex = np.asarray(problem.theta_exact[k0:k1], dtype=float)
        else:
            theta_ex = np.array(problem.theta_exact[k0:k1], dtype=float, copy=True)
            theta_ex[:, ~mesh.interior_edges] = 0.0
        # one matrix-vector product per frame: the same sums as ``(Gen @ θ_exᵀ)ᵀ``
        # without scipy's C-order copy of ``θ_exᵀ`` (|E| × b for a 2g × |E| product)
        gb = mesh.generator_defect[None, :] + rows_product(Gen, theta_ex)  # (b, 2g)
        hx = Hm @ (Pinv @ gb.T)  # (|E|, b)
        u = np.empty(theta_ex.shape)  # θ_ex − hxᵀ, hx read in blocks of columns
        for c in column_blocks(u.shape[1], u.shape[0]):
            np.subtract(theta_ex[:, c], hx[c].T, out=u[:, c])
        del hx
        # the steps u^k − u^{k−1} (the previous block's last frame first), written into
        # one array: the subtractions of ``np.diff`` of the stacked rows, without the stack
        du = np.empty((u.shape[0] - (u_prev is None), u.shape[1]))
        if u_prev is None:
            np.subtract(u[1:], u[:-1], out=du)
        else:
            np.subtract(u[0], u_prev[0], out=du[0])
            np.subtract(u[1:], u[:-1], out=du[1:])
        mb = -np.linalg.solve(Q, A.T @ du.T).T
        r = mb @ A.T  # the residual du + mb Aᵀ, squared, in place (the same sums)
        r += du
        np.square(r, out=r)
        const += 0.5 * float(r.sum())
        del r
        g[k0:k1] = gb
        m[k0 - (u_prev is not None) : k1 - 1] = mb
        u_prev = u[-1:]
    # crossing-corrected variables J = I − C: the same chain with jumps m − ΔC
    return _Chain(
        Q=Q,
        m=m - np.diff(C, axis=0),
        const=const,
        g=g,
        Pinv=Pinv,
        J0=I0,
        J1=I1 - C[n],
        C=C,
    )


def _prelude(
    mesh: TriMesh, problem: GeneratorProblem, o: GeneratorOptions, rule: str
) -> _Chain | GeneratorSequence:
    """What every rounding solver does first: validate, and answer the cases that leave
    no choice (genus 0, fewer than two frames, ``changes: once``). Returns the result, or
    the chain when the solver's own rounding must run."""
    problem.validate(mesh)
    if mesh.genus == 0:
        return _genus0(problem)
    ch = chain_terms(mesh, problem)
    if ch.n < 2:
        return ch.result(problem.N, np.zeros((0, ch.m.shape[1])))
    if o.changes == "once":
        return ch.result(problem.N, ch.once(rule if o.forced_at == "objective" else "fixed"))
    return ch


def _genus0(problem: GeneratorProblem) -> GeneratorSequence:
    n = len(problem.theta_exact) - 1
    z = np.zeros((n + 1, 0))
    return GeneratorSequence(
        alpha=z,
        indices=z.astype(np.int64),
        objective=0.0,
        relaxed_objective=0.0,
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


# ------------------------------------------------ changes: once (the switch indicators)
def _forced(F: np.ndarray) -> np.ndarray:
    return np.flatnonzero(np.asarray(F) != 0)


def _tie_break(n: int, Q: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Tiny per-step penalty ``(n,)`` favouring switches near ``t = 1/2``."""
    scale = 1e-9 * (1.0 + float(np.max(np.abs(F) ** 2 * np.diag(Q), initial=0.0)))
    k = np.arange(1, n + 1)
    return scale * np.abs((k - 0.5) / n - 0.5)


def switch_fixed(times: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Switch every forced cycle at the first frame with ``t ≥ 1/2`` (``changes: once``).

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

    Dynamic programming over the subsets of forced cycles that have switched
    (:math:`2^d` states for ``d`` forced cycles, transitions to supersets); beyond
    :data:`MAX_EXACT` forced cycles, coordinate descent over each cycle's switch frame.
    Among equal costs the switch nearest to ``t = 1/2`` wins.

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
        step = 0.5 * (
            q[None, :]
            + q[:, None]
            - 2.0 * cross
            - 2.0 * lin[None, :]
            + 2.0 * lin[:, None]
            + float(m[k] @ Q @ m[k])
        )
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
