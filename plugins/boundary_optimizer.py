r"""Boundary optimizers (§6.2, eq. 6): ``exact`` (sine transform + one KKT) and ``cg``
(Appendix A, the paper).

One concept — eq. (6) and its two solvers — hence one module longer than most: the frame
assembly (:func:`potentials`, with the exact positions of travelling indices when the
schedule records them) is shared, and each solver is one function of the
optimality conditions below (with the bi-Laplacian Schur complement that both use).
The keyframe potentials are the problem's (the preprocessor's ``ψ_v``, passed by the
runner) or recovered from the keyframe curvatures, ``ψ = Δ0⁺(K − K̄)`` (:func:`lap_pinv`).
Both solve the same problem; they agree to 1e-6 on the shared meshes.

Curvature potential per frame, with the boundary distribution of eq. (6).

Given the splatted interior indices :math:`I^k_v` and loop budgets :math:`r^k_b`,
find the boundary curvatures :math:`K^k_v` (:math:`v` on a loop) of the frames
``k = 1..n-1`` that make the potentials smoothest in time:

.. math::

    \min_{K}\ \tfrac12 \sum_{k=1}^{n} \|ψ^k - ψ^{k-1}\|^2 \quad\text{s.t.}\quad
    Δ_0 ψ^k = K^k - \bar K,\quad K^k_v = 2π I^k_v/N \ (v \text{ interior}),\quad
    \sum_{v∈b} K^k_v = 2π r^k_b / N,                                        \tag{6}

with :math:`ψ^0, ψ^n` the keyframes' potentials. Writing the unknowns as
:math:`x^k = (K^k - \bar K)|_{∂}` (``n_b`` non-ear boundary vertices),
:math:`ψ^k = y^k + M x^k` with :math:`M = Δ_0^+ S` (``S`` lifts boundary values,
Appendix A's ``H``) and :math:`y^k = Δ_0^+ (K^k - \bar K)|_{\mathrm{int}}`, the
optimality conditions are

.. math::

    G\, X L_t + C^⊤ Λ = R, \qquad C X = c, \qquad G = M^⊤ M,

where :math:`X = [x^1 … x^{n-1}]`, :math:`L_t` is the ``(n-1)×(n-1)`` second
difference ``tridiag(-1, 2, -1)``, ``C`` sums over loops and
:math:`R = -M^⊤ [2ỹ^k - ỹ^{k-1} - ỹ^{k+1}]_k` (:math:`ỹ^0 = ψ^0`, :math:`ỹ^n = ψ^n`).

Solvers
-------
``"exact"`` (an improvement over the paper)
    :math:`L_t = Q Λ_t Q` with the orthogonal sine transform
    :math:`Q_{kj} = \sqrt{2/n}\,\sin(πkj/n)`, :math:`λ_j = 4\sin^2(πj/2n)`. In the
    transformed columns every mode solves the same KKT system
    :math:`[G, C^⊤; C, 0]` with right-hand side :math:`(\hat R_j/λ_j, \hat c_j)`,
    eliminated with one ``|B|×|B|`` Schur complement for all frames. ``G⁻¹`` is applied
    either from a Cholesky of the dense Gram matrix (``gram="dense"``, ``n_b`` Laplacian
    solves to form it; the default ``auto`` takes it up to :data:`DENSE_GRAM_MAX`
    boundary vertices) or — ``gram="schur"`` — without forming ``G``:
    since :math:`G = S^⊤ (Δ_0^2)^+ S`, :math:`G^{-1} = Σ + h h^⊤/(1^⊤h)` with
    :math:`Σ` the boundary Schur complement of the bi-Laplacian
    :math:`B_{bb} - B_{bI} B_{II}^{-1} B_{Ib}` (one sparse factorisation) and
    :math:`h = G^{-1}1` (one solve of :math:`B_{II}`, :func:`_gram_inverse_of_ones`). On
    beetle (1136 boundary vertices) this takes ~1.5 s instead of ~20 s, and it is more
    accurate (the dense Gram matrix is ill-conditioned). Option ``gram``.
``"cg"`` (Appendix A, Shariff 1995)
    Constrained conjugate gradients on :math:`X`, matrix-free: every product with
    ``G`` is two multi-right-hand-side Laplacian solves (no ``|V|×|V|`` or
    ``n_b×n_b`` matrix is formed). Stops when
    :math:`\langle Z, Z\rangle \le ε \langle Z_0, Z_0\rangle` for the projected gradient
    ``Z`` (the paper used ``ε = 1e-5``; the default here is ``1e-16``).

Without boundary the splatting determines ``K`` and each frame is one Poisson solve.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any, ClassVar, Literal

import numpy as np
import scipy.linalg as sla
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.errors import SolverError
from polarinterp.mesh import TriMesh
from polarinterp.numerics.distinct import distinct_rows
from polarinterp.numerics.rows import rows_product
from polarinterp.stages.boundary_optimizer import (
    BoundaryOptimizer,
    BoundaryProblem,
    PotentialSequence,
)

__all__ = [
    "CGBoundaryOptimizer",
    "CGBoundaryOptions",
    "ExactBoundaryOptimizer",
    "ExactBoundaryOptions",
    "lap_pinv",
    "potentials",
]

TWO_PI = 2.0 * np.pi
#: Restarts the constrained CG may spend below ``sqrt(tol)`` before it stops (rounding level).
MAX_POLISH = 1000
#: ``gram="auto"`` forms the dense Gram matrix up to this many boundary vertices: its
#: ``n_b`` multi-column Laplacian solves cost less than the bi-Laplacian's factorisation
#: (lion, 36 boundary vertices: eq. 6 0.23 s → 0.08 s; duck, 114: 0.024 → 0.010 s, and a
#: lower objective than the Schur route there), while the Gram matrix's condition
#: (≈ n_b³) stays harmless; beyond, the Schur complement (beetle: 1126).
DENSE_GRAM_MAX = 128

#: ``Y ↦ M Y`` / ``W ↦ Mᵀ W`` and the like: linear maps applied to column blocks.
Apply = Callable[[np.ndarray], np.ndarray]
#: ``solve_boundary(M_apply, MT_apply, C, c, rhs, n, bverts) -> (X, iterations)`` (``rhs``
#: a :class:`BoundaryRHS`).
BoundarySolve = Callable[
    [Apply, Apply, np.ndarray, np.ndarray, "BoundaryRHS", int, np.ndarray],
    tuple[np.ndarray, int],
]


class ExactBoundaryOptions(BaseModel):
    """Options of ``exact``.

    Attributes
    ----------
    gram : {"auto", "schur", "dense"}, default "auto"
        How ``G⁻¹`` is applied: the bi-Laplacian Schur complement plus a rank-one term
        (no dense matrix), or a Cholesky of the dense Gram matrix (``n_b`` Laplacian
        solves); ``auto``: dense up to :data:`DENSE_GRAM_MAX` boundary vertices.
    """

    model_config = ConfigDict(extra="forbid")

    gram: Literal["auto", "schur", "dense"] = "auto"


class CGBoundaryOptions(BaseModel):
    """Options of ``cg`` (constrained CG, Shariff 1995).

    Attributes
    ----------
    tol : float, default 1e-16
        Stopping ratio on the squared preconditioned gradient (the paper used 1e-5).
    max_iter : int or None, default None
        Iteration cap (``None``: ``10 · n_b · (n − 1)``).
    precondition : bool, default True
        Spatial preconditioner: ``G⁻¹`` from the dense Gram matrix up to
        :data:`DENSE_GRAM_MAX` boundary vertices (CG then converges in one or two
        iterations), else the bi-Laplacian Schur complement; ``False`` is closest to the
        paper's Algorithm 1 (ablations only: it stalls on real meshes).
    """

    model_config = ConfigDict(extra="forbid")

    tol: float = Field(default=1e-16, gt=0)
    max_iter: int | None = Field(default=None, ge=1)
    precondition: bool = True


class ExactBoundaryOptimizer(BoundaryOptimizer):
    """Eq. 6 exactly: discrete sine transform in time, one KKT factorisation."""

    name: ClassVar[str] = "exact"
    mesh_factors: ClassVar[tuple[str, ...]] = ("laplacian",)
    Options: ClassVar[type[BaseModel]] = ExactBoundaryOptions
    options: ExactBoundaryOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def optimize(self, mesh: TriMesh, problem: BoundaryProblem) -> PotentialSequence:
        """Smoothest-in-time ``ψ_v`` (see :class:`~polarinterp.stages.BoundaryOptimizer`)."""
        gram = self.options.gram

        def solve(
            M_apply: Apply, MT_apply: Apply, C: np.ndarray, c: np.ndarray, rhs: BoundaryRHS,
            n: int, bverts: np.ndarray,
        ) -> tuple[np.ndarray, int]:  # fmt: skip
            how = gram
            if how == "auto":
                how = "dense" if bverts.size <= DENSE_GRAM_MAX else "schur"
            return _solve_exact(M_apply, MT_apply, C, c, rhs, n, how, mesh, bverts), 0

        return potentials(mesh, problem, solve)


class CGBoundaryOptimizer(BoundaryOptimizer):
    """Eq. 6 by linearly constrained conjugate gradients (the paper's Appendix A)."""

    name: ClassVar[str] = "cg"
    mesh_factors: ClassVar[tuple[str, ...]] = ("laplacian",)
    Options: ClassVar[type[BaseModel]] = CGBoundaryOptions
    options: CGBoundaryOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "iterative"})

    def optimize(self, mesh: TriMesh, problem: BoundaryProblem) -> PotentialSequence:
        """Smoothest-in-time ``ψ_v`` by constrained CG.

        Raises
        ------
        SolverError
            CG did not converge within ``max_iter``.
        """
        o = self.options

        def solve(
            M_apply: Apply, MT_apply: Apply, C: np.ndarray, c: np.ndarray, rhs: BoundaryRHS,
            n: int, bverts: np.ndarray,
        ) -> tuple[np.ndarray, int]:  # fmt: skip
            pc = None
            if o.precondition:
                pc = (
                    _dense_gram_inverse(M_apply, bverts.size)
                    if bverts.size <= DENSE_GRAM_MAX
                    else _schur_preconditioner(mesh, bverts)
                )
            return _solve_cg(
                M_apply, MT_apply, C, c, rhs.R(), n, o.tol, o.max_iter, precond=pc
            )

        return potentials(mesh, problem, solve)


def lap_pinv(mesh: TriMesh, rhs: np.ndarray) -> np.ndarray:
    """``Δ0⁺ rhs`` for ``(|V|,)`` or ``(|V|, k)``: mean-zero projection, ears ignored.

    The result is the mean-zero (over non-ear vertices) potential whose Laplacian is
    ``rhs`` minus its mean over the non-ear vertices (0 at ears). This is the
    symmetric pseudo-inverse used throughout eq. (6).
    """
    keep = ~mesh.ears
    b = np.array(rhs, dtype=float, copy=True)
    if keep.all():
        # no ears: in place, without the gathers and the scatter of the masked rows. The
        # mean of a C-ordered array (as the masked rows are): ``axis=0`` of an F-ordered
        # one is summed pairwise, of a C-ordered one row after row (other bits)
        b -= np.ascontiguousarray(b).mean(axis=0)
        psi = mesh.laplacian_factor.solve(b)
        psi -= np.ascontiguousarray(psi).mean(axis=0)
        return psi
    b[~keep] = 0.0
    b[keep] -= b[keep].mean(axis=0)
    psi = mesh.laplacian_factor.solve(b)
    psi[keep] -= psi[keep].mean(axis=0)
    return psi


def _keyframe_potentials(mesh: TriMesh, problem: BoundaryProblem) -> tuple[np.ndarray, np.ndarray]:
    """The keyframes' ``ψ_v``: the problem's, else ``Δ0⁺(K − K̄)`` of their curvatures."""
    Kbar = mesh.angle_defect
    psi0, psi1 = (
        lap_pinv(mesh, np.asarray(K, dtype=float) - Kbar) if psi is None else np.asarray(psi)
        for psi, K in (
            (problem.psi_start, problem.curvature_start),
            (problem.psi_end, problem.curvature_end),
        )
    )
    return psi0, psi1


def _second_difference_rhs(
    M_T_apply: Apply, psi0: np.ndarray, psi1: np.ndarray, Y: np.ndarray
) -> np.ndarray:
    """``R = −Mᵀ [2ỹ^k − ỹ^{k−1} − ỹ^{k+1}]`` for the interior frames, ``(n_b, n−1)``."""
    full = np.column_stack([psi0, Y, psi1])
    L = 2.0 * full[:, 1:-1] - full[:, :-2] - full[:, 2:]
    return -M_T_apply(L)


def potentials(
    mesh: TriMesh,
    problem: BoundaryProblem,
    solve_boundary: BoundarySolve,
) -> PotentialSequence:
    """Potentials ``ψ_v`` of every frame (§6.2, eq. 6), the boundary block by ``solve_boundary``.

    Parameters
    ----------
    mesh : TriMesh
    problem : BoundaryProblem
        Interior index numerators ``(n+1, |V|)`` and loop budgets ``(n+1, |B|)`` (the
        splatter's schedule), and the keyframes' potentials or curvatures. With the
        schedule's ``sub_edge`` flow the boundary curvature is chosen for the exact
        (unsnapped) positions of travelling indices (:func:`_smeared_curvature`); the
        interior curvature stays the snapped one.
    solve_boundary : callable
        ``solve_boundary(M_apply, MT_apply, C, c, rhs, n, bverts) -> (X, iterations)``:
        the optimality conditions ``G X L_t + Cᵀ Λ = R``, ``C X = c`` of the module notes
        for ``X`` ``(n_b, n−1)``, ``R`` from ``rhs`` (:class:`BoundaryRHS`: ``rhs.R()``,
        or what the Schur route uses instead).

    Returns
    -------
    PotentialSequence
    """
    N = problem.N
    sched = problem.schedule
    vertex_idx = np.asarray(sched.vertex_indices, dtype=np.int64)
    budget = np.asarray(sched.boundary_budget, dtype=np.int64)
    psi0, psi1 = _keyframe_potentials(mesh, problem)
    n = vertex_idx.shape[0] - 1
    nV = mesh.n_vertices
    Kbar = mesh.angle_defect
    inner = mesh.interior_vertices
    psi = np.empty((n + 1, nV))
    psi[0], psi[n] = psi0, psi1
    closed = bool(inner.all())  # no boundary: no masked copies of (n+1, |V|) arrays
    # the interior curvature minus K̄ (0 on the boundary); the prescribed curvature
    # ``Kint = 2π I / N`` itself is formed only after the solves (the same doubles): one
    # (n+1, |V|) array less at the peak (0.8 GB at 1M faces × 200 frames)
    if closed:
        x_int = TWO_PI * vertex_idx / N
        x_int -= Kbar[None, :]
    else:
        x_int = np.where(inner[None, :], TWO_PI * vertex_idx / N - Kbar[None, :], 0.0)
    iters = 0
    bmask = mesh.topology.boundary_vertex_mask & ~mesh.ears
    bverts = np.flatnonzero(bmask)
    if n >= 2:
        if mesh.n_boundary_loops == 0 or bverts.size == 0:
            psi[1:n] = _snapped_potentials(mesh, vertex_idx, x_int).T
        else:
            loop_of = mesh.topology.vertex_loop[bverts]
            nb, nl = bverts.size, mesh.n_boundary_loops
            C = np.zeros((nl, nb))
            C[loop_of, np.arange(nb)] = 1.0
            c = (TWO_PI * budget[1:n] / N - mesh.loop_defect[None, :]).T  # (|B|, n−1)

            def M_apply(X: np.ndarray) -> np.ndarray:  # (n_b, k) -> (|V|, k)
                b = np.zeros((nV, X.shape[1]))
                b[bverts] = X
                return lap_pinv(mesh, b)

            def MT_apply(W: np.ndarray) -> np.ndarray:  # (|V|, k) -> (n_b, k)
                return lap_pinv(mesh, W)[bverts]

            # the boundary curvature follows the exact (unsnapped) positions when known,
            # a loop's total the share of a unit entering or leaving it
            smeared = None if sched.sub_edge is None else _smeared_curvature(
                mesh, N, sched, x_int, bverts
            )
            Z, bshift = (None, None) if smeared is None else smeared
            if bshift is not None and bshift.any():
                c = c + C @ bshift
            else:
                bshift = None
            if Z is None:
                rhs = BoundaryRHS(
                    MT_apply, psi0, psi1, x_int[1:n].T,
                    partial(_snapped_potentials, mesh, vertex_idx, x_int),
                )  # fmt: skip
            else:
                rhs = BoundaryRHS(MT_apply, psi0, psi1, Z, partial(lap_pinv, mesh, Z))
            X, iters = solve_boundary(M_apply, MT_apply, C, c, rhs, n, bverts)
            if bshift is not None:  # the snapped budgets: the unit's loop share back at b
                X = X - bshift
            if Z is None and rhs.potentials is not None:  # the snapped potentials, solved
                psi[1:n] = (rhs.potentials + M_apply(X)).T
            else:
                # ψ = Δ0⁺(K_int − K̄) + Δ0⁺ S X in one solve: the snapped potentials were
                # not needed before (the smeared ones, or none, made R)
                b = x_int[1:n].T.copy()
                b[bverts] += X
                psi[1:n] = lap_pinv(mesh, b).T
                del b
            del rhs, Z  # (|V|, n−1) each: at 1M faces × 200 frames 0.8 GB
    del x_int
    # curvature of every frame: interior prescribed, boundary from the potential
    Kint = TWO_PI * vertex_idx / N  # (n+1, |V|), 0 on the boundary
    lap = rows_product(mesh.laplacian, psi)
    K = Kint if closed else np.where(inner[None, :], Kint, lap + Kbar[None, :])
    del Kint
    keep = ~mesh.ears & inner
    every = bool(keep.all())
    resid = 0.0
    for a in range(0, n + 1, 16):  # a few frames at a time: no (n+1, |V|) temporaries
        d = lap[a : a + 16] - (K[a : a + 16] - Kbar[None, :])
        resid = max(resid, float(np.abs(d if every else d[:, keep]).max(initial=0.0)))
    del lap
    if mesh.n_boundary_loops:
        sums = np.stack([K[:, lp].sum(axis=1) for lp in mesh.boundary_loops], axis=1)
        resid = max(resid, float(np.abs(sums - TWO_PI * budget / N).max(initial=0.0)))
    # the contract's objective, at the returned ψ_v (with ``sub_edge`` the boundary was
    # chosen for the exact positions, so this is at most the literal eq. 6's optimum plus
    # what snapping costs)
    obj = 0.5 * float((np.diff(psi, axis=0) ** 2).sum())
    return PotentialSequence(
        psi_v=psi,
        curvature=K,
        objective=obj,
        status="optimal",
        iterations=int(iters),
        residual=resid,
    )



def _snapped_potentials(mesh: TriMesh, vertex_idx: np.ndarray, x_int: np.ndarray) -> np.ndarray:
    """``Δ0⁺ x_int`` of the interior frames ``(|V|, n−1)``, one solve per distinct frame.

    Frames whose indices repeat (a singularity resting on a vertex, none at all) share
    their column.
    """
    n = vertex_idx.shape[0] - 1
    first, inverse = distinct_rows(vertex_idx[1:n])
    if first.size == n - 1:
        return lap_pinv(mesh, x_int[1:n].T)  # (|V|, n−1)
    return lap_pinv(mesh, x_int[1 + first].T)[:, inverse]


def _smeared_curvature(
    mesh: TriMesh, N: int, sched: Any, x_int: np.ndarray, bverts: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    r"""Interior curvature ``(|V|, n−1)`` (minus ``K̄``) of the exact (unsnapped) positions.

    The schedule's ``sub_edge`` flow ``W`` moves index along each edge from the snapped
    vertex: the interior curvature becomes :math:`K + \tfrac{2π}{N} d_0^⊤ W`
    (:mod:`polarinterp.numerics.subedge`). Eq. 6 chooses the boundary curvature for
    these positions, which change continuously in time, while the potentials it returns
    keep the snapped (integer) interior curvature: the boundary no longer jumps when a
    snap does.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    sched : CurvatureSchedule
        With ``sub_edge`` ``(n+1, |E|)``.
    x_int : (n+1, |V|) float
        Snapped interior curvature minus ``K̄`` (0 on the boundary).

    A unit entering or leaving a boundary loop flows on an edge from a loop's vertex
    ``b`` to an interior vertex: its share at the interior end is in the curvature, the
    rest is the loop's, so the loop's total curvature follows it continuously
    (``boundary_shift``, added to eq. 6's loop constraints); the potentials keep the
    snapped budgets by taking that share back at ``b``.

    Returns
    -------
    curvature : (|V|, n−1) float
        0 on the boundary.
    boundary_shift : (n_b, n−1) float
        The flow's curvature at the boundary vertices ``bverts`` (all 0 without flow on
        edges to loops; ears never have flow: their edges are all on their loop).
    None
        When no interior frame has a flow (the snapped curvature is the exact one).
    """
    import scipy.sparse as sp

    n = x_int.shape[0] - 1
    W = sp.csr_matrix(sched.sub_edge)[1:n]
    if W.nnz == 0:
        return None
    inner = mesh.interior_vertices
    shift = (TWO_PI / N) * np.asarray((W @ mesh.d0).todense())  # (n−1, |V|)
    # the boundary vertices' columns only: no second (|V|, n−1) array
    return np.where(inner[None, :], x_int[1:n] + shift, 0.0).T, shift[:, bverts].T


class BoundaryRHS:
    r"""The right-hand side ``R`` of the optimality conditions, formed on demand.

    ``R = −Mᵀ [2ỹ^k − ỹ^{k−1} − ỹ^{k+1}]_k`` with ``ỹ^k = Δ0⁺ z^k`` the potentials of
    the interior curvature ``z^k`` (``ỹ^0 = ψ^0``, ``ỹ^n = ψ^n``). :meth:`R` solves for
    ``ỹ`` and applies ``Mᵀ`` (two Laplacian solves per frame); the Schur route of
    ``exact`` needs only ``G⁻¹ R``, which it forms from :meth:`second_difference` and
    :meth:`ends` with one bi-Laplacian solve per frame instead
    (:meth:`SchurGram.of_rhs`).

    Parameters
    ----------
    MT_apply : callable
        ``W ↦ Mᵀ W``.
    psi0, psi1 : (|V|,) float
        The keyframes' potentials.
    Z : (|V|, n−1) float
        The interior curvature minus ``K̄`` of the interior frames (0 on the boundary).
    potentials : callable
        ``() ↦ Δ0⁺ Z`` ``(|V|, n−1)``.

    Attributes
    ----------
    potentials : (|V|, n−1) float or None
        ``Δ0⁺ Z`` once :meth:`R` has solved for it.
    """

    def __init__(
        self,
        MT_apply: Apply,
        psi0: np.ndarray,
        psi1: np.ndarray,
        Z: np.ndarray,
        potentials: Callable[[], np.ndarray],
    ) -> None:
        self._MT = MT_apply
        self.psi0, self.psi1 = psi0, psi1
        self.Z = Z
        self._solve = potentials
        self.potentials: np.ndarray | None = None

    def R(self) -> np.ndarray:
        """``R`` ``(n_b, n−1)`` (see the class notes)."""
        self.potentials = self._solve()
        return _second_difference_rhs(self._MT, self.psi0, self.psi1, self.potentials)

    def second_difference(self) -> np.ndarray:
        """``D = [2z^k − z^{k−1} − z^{k+1}]_k`` ``(|V|, n−1)``, ``z^0 = z^n = 0``: then
        ``R = −Sᵀ (Δ0⁺)² D + Mᵀ [ψ^0 e_1ᵀ + ψ^n e_{n−1}ᵀ]``."""
        D = 2.0 * self.Z
        D[:, 1:] -= self.Z[:, :-1]
        D[:, :-1] -= self.Z[:, 1:]
        return D

    def ends(self) -> np.ndarray:
        """``Mᵀ [ψ^0, ψ^n]`` ``(n_b, 2)``: the keyframes' part of the first and last column
        of ``R``."""
        return self._MT(np.column_stack([self.psi0, self.psi1]))


def _solve_exact(
    M_apply: Apply,
    MT_apply: Apply,
    C: np.ndarray,
    c: np.ndarray,
    rhs: BoundaryRHS,
    n: int,
    gram: str,
    mesh: TriMesh,
    bverts: np.ndarray,
) -> np.ndarray:
    """Sine transform in time + one KKT factorisation (see module notes).

    ``gram="dense"`` forms ``G`` (``n_b`` Laplacian solves) and factorises it;
    ``gram="schur"`` applies ``G⁻¹ = Σ + h hᵀ / (1ᵀh)`` with the bi-Laplacian Schur
    complement ``Σ`` (:func:`_schur_preconditioner`) and ``h = G⁻¹ 1`` (closed form),
    so no dense matrix is formed, and ``G⁻¹ R`` without ``R`` (:meth:`SchurGram.of_rhs`).
    """
    k = np.arange(1, n)
    Q = np.sqrt(2.0 / n) * np.sin(np.pi * np.outer(k, k) / n)  # symmetric, orthogonal
    lam = 4.0 * np.sin(np.pi * k / (2.0 * n)) ** 2
    Ginv: Apply
    if gram == "dense":
        Ginv = _dense_gram_inverse(M_apply, bverts.size)
        GinvR = Ginv((rhs.R() @ Q) / lam[None, :])
    else:
        sg = SchurGram(M_apply, MT_apply, mesh, bverts)
        Ginv = sg
        GinvR = (sg.of_rhs(rhs) @ Q) / lam[None, :]  # G⁻¹ commutes with the transform
    ch = c @ Q
    GinvCT = Ginv(C.T.copy())  # (n_b, |B|)
    S = C @ GinvCT  # Schur complement (|B|, |B|)
    mu = np.linalg.solve(S, C @ GinvR - ch)
    Xh = GinvR - GinvCT @ mu
    return Xh @ Q


def _dense_gram_inverse(M_apply: Apply, nb: int) -> Apply:
    """``Y ↦ G⁻¹ Y`` from a Cholesky of the dense Gram matrix ``G = MᵀM`` (``n_b`` solves)."""
    Mfull = M_apply(np.eye(nb))  # (|V|, n_b)
    cho = sla.cho_factor(Mfull.T @ Mfull)

    def Ginv(Y: np.ndarray) -> np.ndarray:
        return sla.cho_solve(cho, Y)

    return Ginv


class SchurGram:
    r"""``Y ↦ G⁻¹ Y`` without forming ``G``, and ``G⁻¹ R`` without forming ``R``.

    With ``Σ`` the boundary Schur complement of ``B = Δ0²`` (kernel: constants),
    ``Σ = lim_{c→∞} (G + c 11ᵀ)⁻¹ = G⁻¹ − h hᵀ/(1ᵀh)`` with ``h = G⁻¹ 1`` (Sherman–
    Morrison), hence ``G⁻¹ = Σ + h hᵀ/(1ᵀh)``; ``h`` in closed form
    (:func:`_gram_inverse_of_ones`).

    For ``g = Sᵀ B⁺ f`` (the boundary values of ``u = (Δ0⁺)² f``), the interior rows of
    ``B u = P f`` (``P`` the mean-zero projection on the non-ear vertices) eliminate
    ``u_I``: ``Σ g = (P f)_b − B_bI B_II⁻¹ (P f)_I``, and ``hᵀ g = u_hᵀ f`` with
    ``u_h = (Δ0⁺)² S h``. So ``G⁻¹ Sᵀ B⁺ f`` is one solve of ``B_II`` per column, where
    forming ``R`` and applying ``G⁻¹`` took two Laplacian solves and one of ``B_II``
    (:meth:`of_rhs`).

    Parameters
    ----------
    M_apply, MT_apply : callable
        ``M = Δ0⁺ S`` and ``Mᵀ`` on column blocks.
    mesh : TriMesh
    bverts : (n_b,) int
        The non-ear boundary vertices.
    """

    def __init__(self, M_apply: Apply, MT_apply: Apply, mesh: TriMesh, bverts: np.ndarray) -> None:
        self._M = M_apply
        self._mesh = mesh
        self._bverts = bverts
        self._schur = _schur_preconditioner(mesh, bverts, shift=False)
        self.h = _gram_inverse_of_ones(M_apply, MT_apply, mesh, bverts, self._schur)
        self._den = float(self.h.sum())

    def __call__(self, Y: np.ndarray) -> np.ndarray:
        """``G⁻¹ Y`` for ``Y`` ``(n_b, k)``."""
        return self._schur(Y) + np.outer(self.h, self.h @ Y) / self._den

    def of_potential_rhs(self, f: np.ndarray) -> np.ndarray:
        """``G⁻¹ Sᵀ (Δ0⁺)² f`` ``(n_b, k)`` for ``f`` ``(|V|, k)`` (ears ignored)."""
        mesh, bverts = self._mesh, self._bverts
        _, BbI, fac, _ = _bilaplacian_schur(mesh, bverts)
        keep = np.flatnonzero(~mesh.ears)
        pos = np.full(mesh.n_vertices, -1)
        pos[keep] = np.arange(keep.size)
        inner = np.ones(keep.size, dtype=bool)
        inner[pos[bverts]] = False
        Pf = np.asarray(f, dtype=float)[keep]  # a copy: projected in place
        Pf -= Pf.mean(axis=0)
        sigma_g = Pf[pos[bverts]] - BbI @ fac.solve(np.ascontiguousarray(Pf[inner]))
        u_h = lap_pinv(mesh, self._M(self.h.reshape(-1, 1)))[:, 0]  # (Δ0⁺)² S h
        return sigma_g + np.outer(self.h, u_h[keep] @ Pf) / self._den

    def of_rhs(self, rhs: BoundaryRHS) -> np.ndarray:
        """``G⁻¹ R`` ``(n_b, n−1)`` of eq. 6's right-hand side (:class:`BoundaryRHS`):
        ``R = −Sᵀ B⁺ D + Mᵀ [ψ^0 e_1ᵀ + ψ^n e_{n−1}ᵀ]``."""
        out = -self.of_potential_rhs(rhs.second_difference())
        ends = self(rhs.ends())
        out[:, 0] += ends[:, 0]
        out[:, -1] += ends[:, 1]
        return out


#: :func:`_gram_inverse_of_ones` falls back to CG when its refined ``h`` leaves a
#: relative residual ``‖G h − 1‖∞`` above this (measured: beetle 9e-12 after the one
#: refinement step, CG at ``rtol = 1e-14`` 1e-9).
GRAM_ONES_TOL = 1e-8


def _gram_inverse_of_ones(
    M_apply: Apply, MT_apply: Apply, mesh: TriMesh, bverts: np.ndarray, schur: Apply
) -> np.ndarray:
    r"""``h = G⁻¹ 1`` ``(n_b,)`` from one solve of the bi-Laplacian's interior block.

    ``u = (Δ0⁺)² S h`` is mean-zero with ``u_b = G h = 1`` and
    ``Δ0² u = S h − (1ᵀh/|V'|) 1`` (``V'`` the non-ear vertices), so
    ``u = 1 + w``, ``w_b = 0``, ``w_I = −α B_II⁻¹ 1_I`` with ``α = |V'| / (1ᵀ B_II⁻¹ 1_I)``
    (mean zero), and ``h = (Δ0² u)_b + α 1 = α (1 − B_bI B_II⁻¹ 1_I)``. The interior
    solve is as ill-conditioned as ``B_II``, so one step of refinement follows,
    ``h += G⁻¹ (1 − G h)`` with ``G⁻¹`` from this ``h`` (two Laplacian solves and one of
    ``B_II``): on beetle that leaves ``‖G h − 1‖∞`` at 9e-12 (CG preconditioned by
    ``Σ``, which this replaces: 1e-9 in 6 iterations, 0.06 s; the two agree to 6e-14
    relative). Above :data:`GRAM_ONES_TOL` that CG finishes from this ``h``.

    Parameters
    ----------
    M_apply, MT_apply : callable
        ``M = Δ0⁺ S`` and ``Mᵀ`` on column blocks.
    mesh : TriMesh
    bverts : (n_b,) int
        The non-ear boundary vertices.
    schur : callable
        ``Y ↦ Σ Y`` (:func:`_schur_preconditioner` with ``shift=False``).

    Raises
    ------
    SolverError
        The CG fallback did not converge.
    """
    import scipy.sparse.linalg as spla

    _, BbI, fac, _ = _bilaplacian_schur(mesh, bverts)
    nb = bverts.size
    n_keep = int(np.count_nonzero(~mesh.ears))
    z = np.asarray(fac.solve(np.ones((BbI.shape[1], 1))))[:, 0]
    alpha = n_keep / float(z.sum())
    h = alpha * (1.0 - BbI @ z)
    one = np.ones(nb)

    def G(y: np.ndarray) -> np.ndarray:
        return MT_apply(M_apply(y.reshape(nb, 1))).ravel()

    r = one - G(h)
    h = h + schur(r.reshape(nb, 1)).ravel() + h * (float(h @ r) / float(h.sum()))
    if np.abs(one - G(h)).max() <= GRAM_ONES_TOL:
        return h
    sigma_pc = _schur_preconditioner(mesh, bverts)
    op = spla.LinearOperator((nb, nb), matvec=G, dtype=float)
    pc = spla.LinearOperator(
        (nb, nb), matvec=lambda y: sigma_pc(y.reshape(nb, 1)).ravel(), dtype=float
    )
    h, info = spla.cg(op, one, x0=h, rtol=1e-14, atol=0.0, maxiter=200, M=pc)
    if info != 0:
        raise SolverError(f"eq. 6 (schur): CG for G⁻¹1 did not converge (info={info})")
    return h


def _bilaplacian_schur(mesh: TriMesh, bverts: np.ndarray) -> tuple[Any, Any, Any, float]:
    """The pieces of the bi-Laplacian's boundary Schur complement, built once per mesh.

    ``B = Δ0²`` on the non-ear vertices, split into boundary (``bverts``) and interior
    blocks; ``B_II`` (positive definite: the interior block of a PSD matrix whose kernel,
    the constants, is not supported on the interior) is factorised through the mesh's
    Poisson backend (:meth:`TriMesh.factor`, with its ordering and refinement) and owned
    by the mesh's factor cache (``mesh.factors``): it depends on the mesh only. Returns
    ``(B_bb, B_bI, factor, σ)``.
    """
    import scipy.sparse as sp

    def build() -> tuple[Any, Any, Any, float]:
        keep = np.flatnonzero(~mesh.ears)
        L = sp.csr_matrix(mesh.laplacian)[keep][:, keep]
        B = (L @ L).tocsr()
        pos = np.full(mesh.n_vertices, -1)
        pos[keep] = np.arange(keep.size)
        bpos = pos[bverts]
        ipos = np.setdiff1d(np.arange(keep.size), bpos)
        Bbb = B[bpos][:, bpos]
        BbI = B[bpos][:, ipos].tocsr()
        BII = B[ipos][:, ipos].tocsc()
        fac = mesh.factor(BII, np.zeros(0, dtype=np.int64))
        return Bbb, BbI, fac, float(Bbb.diagonal().mean())

    key = "eq6.bilaplacian_schur:" + str(hash(np.asarray(bverts).tobytes()))
    return mesh.factors.get(key, build)


def _schur_preconditioner(mesh: TriMesh, bverts: np.ndarray, shift: bool = True) -> Apply:
    """Approximate ``G⁻¹`` by the boundary Schur complement of the bi-Laplacian.

    ``G = Sᵀ (Δ0⁺)² S = Sᵀ (Δ0²)⁺ S``; were ``Δ0²`` invertible, its inverse's boundary
    block would be inverted exactly by the Schur complement
    ``B_bb − B_bI B_II⁻¹ B_Ib`` (``B = Δ0²`` on the non-ear vertices). The kernel of
    ``Δ0`` (constants) makes this exact up to a rank-two term, so preconditioned CG
    needs only a few iterations. Returns ``Y ↦ (Schur + σ 11ᵀ/n_b) Y`` (positive
    definite; the ``11ᵀ`` direction is fixed by the constraints anyway), or the plain
    Schur complement with ``shift=False``. Both share one cached factorisation
    (:func:`_bilaplacian_schur`).
    """
    Bbb, BbI, fac, sigma = _bilaplacian_schur(mesh, bverts)
    nb = bverts.size

    def apply(Y: np.ndarray) -> np.ndarray:
        out = Bbb @ Y - BbI @ fac.solve(np.asarray(BbI.T @ Y))
        if not shift:
            return out
        return out + (sigma / nb) * Y.sum(axis=0, keepdims=True)

    return apply


def _solve_cg(
    M_apply: Apply,
    MT_apply: Apply,
    C: np.ndarray,
    c: np.ndarray,
    R: np.ndarray,
    n: int,
    tol: float,
    max_iter: int | None,
    restart: int = 50,
    precond: Apply | None = None,
) -> tuple[np.ndarray, int]:
    """Constrained CG of Shariff (1995) as in the paper's Algorithm 1.

    Safeguards beyond Algorithm 1: the time part of the operator is preconditioned
    (``Y ↦ Y L_t⁻¹``; it commutes with the loop-sum constraint), optionally the spatial
    part too (``precond``, an approximation of ``G⁻¹``; the projection then uses the
    preconditioned metric), the iterate is re-projected onto the constraints after every
    step and the gradient recomputed from ``X`` every ``restart`` iterations (rounding
    otherwise stalls CG); below ``sqrt(tol)`` every step restarts from the true gradient.
    Stops at ``⟨r, z⟩ ≤ tol ⟨r₀, z₀⟩``, or — returning the iterate with the smallest true
    ``⟨r, z⟩`` — once below ``sqrt(tol)`` after three restarts without improvement or
    :data:`MAX_POLISH` restarts in all (rounding level: with inner solves at their
    backward-error floor the true gradient then fluctuates instead of decreasing).
    """
    nb = C.shape[1]
    k = n - 1
    CCt = C @ C.T
    Lt = 2.0 * np.eye(k) - np.eye(k, k=1) - np.eye(k, k=-1)
    Lt_inv = np.linalg.inv(Lt)
    if precond is None:
        CCt_inv_C = np.linalg.solve(CCt, C)

        def zeta(Y: np.ndarray) -> np.ndarray:
            return (Y - C.T @ (CCt_inv_C @ Y)) @ Lt_inv

    else:
        W = precond(C.T.copy())  # (n_b, |B|)
        K = C @ W

        def zeta(Y: np.ndarray) -> np.ndarray:
            PY = precond(Y)
            return (PY - W @ np.linalg.solve(K, W.T @ Y)) @ Lt_inv

    def f(Y: np.ndarray) -> np.ndarray:  # G Y L_t
        return MT_apply(M_apply(Y @ Lt))

    X = C.T @ np.linalg.solve(CCt, c)  # feasible start
    Gr = f(X) - R
    Z = zeta(Gr)
    E = -Z
    rz = float((Gr * Z).sum())
    rz0 = rz
    if max_iter is None:
        max_iter = 10 * nb * k + 10
    it = 0
    best, X_best, fails, polish = rz, X.copy(), 0, 0
    while rz > tol * rz0 and rz > 0.0:
        if it >= max_iter:
            raise SolverError(
                f"boundary CG (eq. 6) did not converge in {max_iter} iterations "
                f"(gradient ratio {rz / rz0:.2e} > {tol:.1e})"
            )
        O = f(E)
        alpha = -float((Gr * E).sum()) / float((O * E).sum())
        X = X + alpha * E
        X -= C.T @ np.linalg.solve(CCt, C @ X - c)  # stay on the constraint set
        it += 1
        Gr = Gr + alpha * O
        Z = zeta(Gr)
        rz_new = float((Gr * Z).sum())
        if it % restart == 0 or rz_new <= np.sqrt(tol) * rz0:
            # restart from the true gradient; keep the iterate with the smallest one
            Gr = f(X) - R
            Z = zeta(Gr)
            E = -Z
            rz = float((Gr * Z).sum())
            if rz < best:
                best, X_best, fails = rz, X.copy(), 0
            else:
                fails += 1
            if best <= np.sqrt(tol) * rz0:
                polish += 1
                if fails >= 3 or polish > MAX_POLISH:
                    return X_best, it  # rounding level reached
        else:
            E = -Z + (rz_new / rz) * E
            rz = rz_new
    return X, it
