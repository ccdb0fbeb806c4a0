r"""Detail interpolators (§8, eq. 8): ``closed`` (closed form) and ``cg`` (the paper).

.. math::

    \min_{ψ_f^1..ψ_f^{n-1}} \tfrac12 \sum_{k=1}^{n} \|θ^k - θ^{k-1}\|^2,\qquad
    θ^k = g^k + d_1^⊤ ψ^k_f,\quad g^k = ⋆_1 d_0 ψ^k_v + H α^k,            \tag{8}

on interior edges, with :math:`ψ_f^0, ψ_f^n` the keyframes' and ``ψ_f`` constant along
each boundary loop (reduced face unknowns, ``d1_r = mesh.d1_reduced``). Each frame's
``ψ_f`` is returned with mean zero (the constant only rotates the frame globally, which
§9's synchronisation fixes).

Implementations
---------------
``closed`` (an improvement over the paper)
    Split :math:`g^k = d_1^⊤ β^k + r^k` (least squares, one factorisation of
    :math:`d_{1r} d_{1r}^⊤` for all frames). The objective separates into
    :math:`\|d_1^⊤(φ^k - φ^{k-1})\|^2 + \|r^k - r^{k-1}\|^2` with
    :math:`φ^k = β^k + ψ^k_f`, minimised by the linear path
    :math:`φ^k = (1 - k/n) φ^0 + (k/n) φ^n`:
    :math:`ψ_f^k = \mathrm{lerp}(β^0 + ψ_f^0, β^n + ψ_f^n; k/n) - β^k`.
``cg`` (the paper)
    Conjugate gradients on the stacked normal equations
    :math:`(L_t ⊗ d_{1r}d_{1r}^⊤)\,Ψ = -[d_{1r}(2g^k - g^{k-1} - g^{k+1})]_k` (ends
    moved to the right-hand side), optionally preconditioned by the per-frame
    block :math:`(2 d_{1r}d_{1r}^⊤)^{-1}`.

Both then keep every frame's connection legal (option ``legalize``, on by default; off
in ``configs/paper.yaml``): where an interior edge's rotation reaches ``π/N`` the detail
function gets the smallest local correction that brings it under ``(1 − margin) π/N``
(:mod:`polarinterp.numerics.legalize`), so that the field shows principal matching
exactly the prescribed singularities. Before that, ``DetailProblem.offsets`` (the
sub-edge positions of travelling singularities, :mod:`polarinterp.numerics.subedge`) are
added to the optimum (and the sum re-centred to mean zero) in every frame whose offset is
not zero (a frame with a zero offset keeps the optimum's own values, bit for bit); a
frame that cannot be made legal with its offset is legalised without it. The stage's
objective is eq. 8 at the returned (offset, corrected) detail;
``legalization.objective_before`` keeps the unconstrained optimum.
The two agree to 1e-8.

Streaming (:meth:`~polarinterp.stages.DetailInterpolator.stream`): ``closed`` computes a
block of frames from that block and the two end frames alone (:class:`ClosedDetailStream`:
the ends' potentials once, then one solve per frame, the legalisation per frame against
the keyframes' bounds, eq. 8's objective accumulated step by step), so a long run never
holds ``(n+1, |F|)``. ``cg`` couples every frame in one system and keeps the default
(whole solve, rows handed out).

Both solvers, their legalisation and the streamed closed form solve one equation:
one concept, hence one module.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar, Literal

import numpy as np
import scipy.sparse.linalg as spla
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.errors import InputError, SolverError
from polarinterp.mesh import TriMesh
from polarinterp.numerics.legalize import LegalizeResult, WarmStart, interior_rotation
from polarinterp.numerics.rows import column_blocks, rows_product
from polarinterp.numerics.subedge import legalize_with_offsets, release_crossing_solves
from polarinterp.stages.detail_interpolator import (
    DetailInterpolator,
    DetailProblem,
    DetailSequence,
    DetailStream,
)

__all__ = [
    "CGDetailInterpolator",
    "CGDetailOptions",
    "ClosedDetailInterpolator",
    "ClosedDetailOptions",
    "ClosedDetailStream",
    "LegalizeOptions",
    "detail_sequence",
]

#: ``inner(g, e0, e1) -> (reduced ψ_f (|F_r|, n−1), iterations)``.
InnerSolve = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, int]]


class LegalizeOptions(BaseModel):
    """Options shared by both detail interpolators.

    Attributes
    ----------
    legalize : bool, default True
        Correct the detail function where an edge's rotation reaches ``π/N``
        (:func:`polarinterp.numerics.legalize.legalize_detail`); the paper does not.
    margin : float, default 0.05
        Corrected edges end at ``(1 − margin) π/N``.
    """

    model_config = ConfigDict(extra="forbid")

    legalize: bool = True
    margin: float = Field(default=0.05, ge=0.0, lt=1.0)


class ClosedDetailOptions(LegalizeOptions):
    """Options of ``closed`` (one factorisation, n solves; plus :class:`LegalizeOptions`)."""


class CGDetailOptions(LegalizeOptions):
    """Options of ``cg`` (plus :class:`LegalizeOptions`).

    Attributes
    ----------
    tol : float, default 1e-13
        Relative residual of the stacked normal equations.
    max_iter : int or None, default None
        Iteration cap.
    preconditioner : {"kronecker", "block", "none"} or bool, default "kronecker"
        ``"kronecker"``: :math:`L_t^{-1} ⊗ (d_{1r} d_{1r}^⊤)^{-1}`, the inverse of the
        stacked operator itself (one multi-right-hand-side solve and an
        ``(n−1)×(n−1)`` product per iteration; CG then stops after one or two
        iterations); ``"block"`` (``true``): the per-frame block
        :math:`(2 d_{1r}d_{1r}^⊤)^{-1}` (κ of :math:`L_t`, ~n²/π²: hundreds of
        iterations at n = 50); ``"none"`` (``false``): the paper's plain CG.
    """

    tol: float = Field(default=1e-13, gt=0)
    max_iter: int | None = Field(default=None, ge=1)
    preconditioner: Literal["kronecker", "block", "none"] | bool = "kronecker"


def detail_sequence(
    mesh: TriMesh,
    problem: DetailProblem,
    inner: InnerSolve,
    options: LegalizeOptions,
    name: str,
) -> DetailSequence:
    """Eq. 8 for ``problem``: frames ``1..n−1`` by ``inner``, then legalisation.

    Parameters
    ----------
    mesh : TriMesh
    problem : DetailProblem
    inner : callable
        ``inner(g, e0, e1) -> (reduced ψ_f (|F_r|, n−1), iterations)`` with ``g`` the
        smooth connection ``(n+1, |E|)`` and ``e0, e1`` the keyframes' reduced detail.
    options : LegalizeOptions
    name : str
        The implementation, for messages.

    Returns
    -------
    DetailSequence
        ``psi_f`` mean zero per frame; rows 0 and n are the keyframes'. With
        ``problem.offsets`` they are added to the optimum in the frames ``1..n−1`` before
        legalisation; a frame the legalisation cannot make legal with its offset is
        legalised again without it (``legalization.sub_edge_dropped``,
        :func:`polarinterp.numerics.subedge.legalize_with_offsets`).
    """
    g = np.asarray(problem.connection, dtype=float)
    psi_f0 = np.asarray(problem.psi_f_start, dtype=float)
    psi_f1 = np.asarray(problem.psi_f_end, dtype=float)
    n = g.shape[0] - 1
    out = np.empty((n + 1, mesh.n_faces))
    out[0], out[n] = psi_f0, psi_f1
    iters = 0
    if n >= 2:
        red, iters = inner(g, _reduced(mesh, psi_f0), _reduced(mesh, psi_f1))
        full = red[mesh.face_group].T
        out[1:n] = full - full.mean(axis=1, keepdims=True)
    # every frame's rotations on the interior edges, once: eq. 8's objective at the
    # optimum, then (with the offsets' rows replaced) the legalisation's input, which
    # hands back those of what it returns (the objective of the result)
    th_opt = interior_rotation(mesh, g, out)
    optimum = _steps(th_opt)
    th = th_opt  # of out
    changed = False  # whether out is no longer the optimum (offsets, corrections)
    offsets = None if problem.offsets is None else np.asarray(problem.offsets, dtype=float)
    if n >= 2 and offsets is not None:  # travelling singularities at their exact positions
        if offsets.shape != out.shape:
            raise InputError(
                f"detail_interpolator '{name}': offsets must be {out.shape}, got {offsets.shape}"
            )
        moved = 1 + np.flatnonzero(np.any(offsets[1:n] != 0.0, axis=1))  # zero rows: as none
        if moved.size:
            full = out[moved] + offsets[moved]
            out[moved] = full - full.mean(axis=1, keepdims=True)
            th = th_opt.copy()
            th[moved] = interior_rotation(mesh, g[moved], out[moved])
            changed = True
        else:
            offsets = None
    legal = None
    if options.legalize:
        if problem.N is None:
            raise InputError(
                f"detail_interpolator '{name}': legalize needs the symmetry order "
                "(DetailProblem.N); pass it or set legalize: false"
            )
        lr, dropped = legalize_with_offsets(
            mesh, int(problem.N), g, out, offsets, margin=options.margin, theta_in=th
        )
        legal = lr.to_dict()
        if dropped:
            legal["sub_edge_dropped"] = [int(k) for k in dropped]
        if lr.corrected or dropped:  # the objective of what is returned
            legal["objective_before"] = optimum  # eq. 8's unconstrained optimum
            out = lr.psi_f
            changed = True
        assert lr.theta_in is not None
        th = lr.theta_in  # of lr.psi_f: th itself (corrected in place) or its copy
    objective = _steps(th) if changed else optimum
    release_crossing_solves(mesh)  # the offsets are done
    return DetailSequence(
        psi_f=out,
        objective=objective,
        status="optimal",
        iterations=int(iters),
        legalization=legal,
    )


class ClosedDetailInterpolator(DetailInterpolator):
    """Eq. 8 in closed form: lerp of the least-squares face potentials (one factorisation)."""

    name: ClassVar[str] = "closed"
    mesh_factors: ClassVar[tuple[str, ...]] = ("face_laplacian",)
    Options: ClassVar[type[BaseModel]] = ClosedDetailOptions
    options: ClosedDetailOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"exact"})

    def interpolate(self, mesh: TriMesh, problem: DetailProblem) -> DetailSequence:
        """Smoothest-in-time detail function (:class:`~polarinterp.stages.DetailInterpolator`)."""

        def inner(g: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> tuple[np.ndarray, int]:
            n = g.shape[0] - 1
            beta = _solve_runs(mesh, g)  # (|F_r|, n+1)
            k = np.arange(n + 1) / n
            phi = np.outer(beta[:, 0] + e0, 1 - k) + np.outer(beta[:, n] + e1, k)
            return (phi - beta)[:, 1:n], 0

        return detail_sequence(mesh, problem, inner, self.options, self.name)

    def stream(self, mesh: TriMesh, problem: DetailProblem) -> DetailStream:
        """Eq. 8 block by block (:class:`ClosedDetailStream`; the same solution)."""
        return ClosedDetailStream(mesh, problem, self.options, self.name)


class ClosedDetailStream(DetailStream):
    """The closed form of eq. 8 computed a block of frames at a time.

    ``ψ_f^k = lerp(β^0 + ψ_f^0, β^n + ψ_f^n; k/n) − β^k`` needs frame ``k`` and the two
    ends only: the ends' ``β`` are solved once here, each block's frames with one solve of
    the face Laplacian per frame. Offsets, the legalisation (each block together with the
    two keyframes, whose rotations bound the others', as in the whole solve) and eq. 8's
    objective (the step from the previous block's last frame carried over) follow frame
    by frame. Equal to :meth:`ClosedDetailInterpolator.interpolate` to rounding.

    Parameters
    ----------
    mesh : TriMesh
    problem : DetailProblem
        Its ``connection`` and ``offsets`` may be lazy ``FrameArray`` s.
    options : LegalizeOptions
    name : str
    """

    def __init__(
        self, mesh: TriMesh, problem: DetailProblem, options: LegalizeOptions, name: str
    ) -> None:
        self.mesh, self.problem, self.options, self.name = mesh, problem, options, name
        self.n = len(problem.connection) - 1
        if self.n < 1:
            raise InputError(f"detail_interpolator '{name}': needs at least two frames")
        if options.legalize and problem.N is None:
            raise InputError(
                f"detail_interpolator '{name}': legalize needs the symmetry order "
                "(DetailProblem.N); pass it or set legalize: false"
            )
        n = self.n
        self.psi0 = np.asarray(problem.psi_f_start, dtype=float)
        self.psi1 = np.asarray(problem.psi_f_end, dtype=float)
        self.g0 = np.asarray(problem.connection[0], dtype=float)
        self.gn = np.asarray(problem.connection[n], dtype=float)
        beta = mesh.face_laplacian_factor.solve(mesh.d1_reduced @ np.stack([self.g0, self.gn]).T)
        self.a0 = beta[:, 0] + _reduced(mesh, self.psi0)
        self.a1 = beta[:, 1] + _reduced(mesh, self.psi1)
        # the row before the next block's and its β (a run of equal rows goes on)
        self.last: tuple[np.ndarray, np.ndarray] = (self.g0, beta[:, 0].copy())
        self.next = 0
        self.prev: tuple[np.ndarray, np.ndarray] | None = None  # θ of the last frame
        self.optimum = 0.0  # eq. 8 at the unconstrained optimum (offsets and corrections off)
        self.objective = 0.0  # eq. 8 at what is handed out
        self.legal: dict | None = None
        self.dropped: list[int] = []
        self.changed = False
        self.warm = WarmStart()  # the last QP's active set, handed on from block to block
        # the keyframes' rotations on the interior edges, once: every block's legalisation
        # is bounded by them (the same rows interior_rotation gives stacked with a block)
        self.th_keys: tuple[np.ndarray, np.ndarray] | None = None
        if options.legalize:
            th = interior_rotation(mesh, np.stack([self.g0, self.gn]),
                                   np.stack([self.psi0, self.psi1]))  # fmt: skip
            self.th_keys = (th[0], th[1])

    def _accumulate(self, th_opt: np.ndarray, th_out: np.ndarray) -> None:
        """Eq. 8's steps of the block from the rotations of its rows ``(rows, |E_int|)``:
        ``th_opt`` at the unconstrained optimum, ``th_out`` of what is handed out (the
        same array where the two are the same: each step's sum is then formed once)."""
        for k in range(th_opt.shape[0]):
            a, b = th_opt[k], th_out[k] if th_out is not th_opt else th_opt[k]
            if self.prev is not None:
                step = 0.5 * float(((a - self.prev[0]) ** 2).sum())
                self.optimum += step
                if b is a and self.prev[1] is self.prev[0]:
                    self.objective += step
                else:
                    self.objective += 0.5 * float(((b - self.prev[1]) ** 2).sum())
            self.prev = (a, b)

    def frames(self, start: int, stop: int) -> np.ndarray:
        """Detail functions of frames ``start..stop−1`` (consecutive blocks, in order).

        Each row's rotations on the interior edges are formed once: at the optimum (eq.
        8's objective), with the offsets (when there are any), and handed to the
        legalisation, which returns those of what it hands back. The block's detail
        functions and rotations are written between rows for the two keyframes', so that
        the legalisation's stack (keyframe, the block's interior frames, keyframe) is a
        view, not a copy.
        """
        if start != self.next or not start < stop <= self.n + 1:
            raise InputError(
                f"detail_interpolator '{self.name}': frames {start}..{stop - 1} requested, "
                f"expected the block starting at frame {self.next}"
            )
        self.next = stop
        mesh, n, nb = self.mesh, self.n, stop - start
        g = np.asarray(self.problem.connection[start:stop], dtype=float)
        buf = np.empty((nb + 2, mesh.n_faces))  # psi0, the block's rows, psi1
        buf[0], buf[-1] = self.psi0, self.psi1
        out = buf[1:-1]
        ks = np.arange(max(start, 1), min(stop, n))  # the interior frames of the block
        rows = ks - start
        if start == 0:
            out[0] = self.psi0
        if stop == n + 1:
            out[-1] = self.psi1
        if ks.size:  # rows r0..r1−1 (consecutive)
            r0, r1 = int(rows[0]), int(rows[-1]) + 1
            beta = _solve_runs(mesh, g[r0:r1], self.last)
            self.last = (g[r1 - 1].copy(), beta[:, -1].copy())
            t = ks / n
            phi = np.outer(self.a0, 1 - t) + np.outer(self.a1, t)
            phi -= beta
            full = phi[mesh.face_group]  # (|F|, k): frames as columns
            mean = full.mean(axis=0)  # the sums of ``full.T.mean(axis=1)``, the same bits
            for c in column_blocks(mesh.n_faces, r1 - r0):  # out's rows = fullᵀ − mean
                np.subtract(full[c].T, mean[:, None], out=out[r0:r1, c])
            del beta, phi, full
        legal = self.options.legalize and ks.size > 0
        tbuf = None  # th_keys[0], the block's rotations, th_keys[1]
        if legal:
            assert self.th_keys is not None
            tbuf = np.empty((nb + 2, self.th_keys[0].size))
            tbuf[0], tbuf[-1] = self.th_keys
        # at eq. 8's optimum, every row of the block
        th_opt = interior_rotation(mesh, g, out, None if tbuf is None else tbuf[1:-1])
        th = th_opt  # of out
        off = None
        if ks.size and self.problem.offsets is not None:
            off = np.asarray(self.problem.offsets[start:stop], dtype=float)
            if off.shape != out.shape:
                raise InputError(
                    f"detail_interpolator '{self.name}': offsets must be "
                    f"({n + 1}, {mesh.n_faces}), got rows of shape {off.shape[1:]}"
                )
            moved = rows[np.any(off[rows] != 0.0, axis=1)]  # a zero row changes nothing
            if moved.size:
                full = out[moved] + off[moved]
                out[moved] = full - full.mean(axis=1, keepdims=True)
                if tbuf is not None:
                    tbuf = tbuf.copy()  # th_opt stays the optimum's
                    th = tbuf[1:-1]
                else:
                    th = th_opt.copy()
                th[moved] = interior_rotation(mesh, g[moved], out[moved])
            else:
                off = None
        if legal:
            assert tbuf is not None
            # the stack: the keyframes' rows unless the block holds them itself
            a, b = (1 if start == 0 else 0), (nb + 1 if stop == n + 1 else nb + 2)
            theta = tbuf[a:b]  # th's rows inside: corrected in place
            lr, changed = self._legalize(g, buf[a:b], theta, off, ks, rows)
            assert lr.theta_in is not None
            if lr.corrected and th is th_opt:  # the optimum's rows, for the objective
                th = th_opt.copy()
                c = rows[np.asarray(lr.corrected, dtype=np.int64) - 1]
                th_opt[c] = interior_rotation(mesh, g[c], out[c])
            if lr.theta_in is not theta:
                th[rows] = lr.theta_in[1:-1]
            if changed:
                out[rows] = lr.psi_f[1:-1]
        self._accumulate(th_opt, th)
        return out

    def _legalize(
        self, g: np.ndarray, ps: np.ndarray, theta: np.ndarray, off: np.ndarray | None,
        ks: np.ndarray, rows: np.ndarray,
    ) -> tuple[LegalizeResult, bool]:
        """Legalise the block's interior frames, stacked between the two keyframes.

        ``ps`` and ``theta`` are that stack's detail functions and their rotations on
        the interior edges (views of the block's buffers; ``ps`` is not changed,
        ``theta`` is corrected in place). Returns the result and whether its detail
        functions are to be handed out (a frame corrected or its offset dropped); the
        report is added to the stream's.
        """
        assert self.problem.N is not None
        gs = os_ = None  # read only for the offsets (their snapped fields)
        if off is not None:
            gs = np.vstack([self.g0[None], g[rows], self.gn[None]])
            os_ = np.zeros_like(ps)
            os_[1:-1] = off[rows]
        lr, dropped = legalize_with_offsets(
            self.mesh, int(self.problem.N), gs, ps, os_, margin=self.options.margin,
            warm=self.warm, theta_in=theta,
        )  # fmt: skip
        frame = {j + 1: int(k) for j, k in enumerate(ks)}
        part = lr.to_dict()
        if self.legal is None:
            self.legal = _empty_legal()
        for key in ("corrected_frames", "failed_frames"):
            self.legal[key] += [frame[j] for j in part[key]]
        for key in ("max_rotation_before", "max_rotation_after", "max_correction"):
            self.legal[key] = max(self.legal[key], part[key])
        for key, count in part["qp_solves"].items():
            self.legal["qp_solves"][key] += count
        self.dropped += [frame[j] for j in dropped]
        changed = bool(lr.corrected or dropped)
        self.changed |= changed
        return lr, changed

    def result(self) -> DetailSequence:
        """Objective, status and legalisation of the whole solution (``psi_f`` ``None``)."""
        if self.next != self.n + 1:
            raise InputError(
                f"detail_interpolator '{self.name}': result() before every frame was handed "
                f"out (frames {self.next}..{self.n} missing)"
            )
        legal = None
        if self.options.legalize:
            legal = dict(self.legal) if self.legal is not None else _empty_legal()
            if self.dropped:
                legal["sub_edge_dropped"] = sorted(self.dropped)
            if self.changed:
                legal["objective_before"] = self.optimum
        release_crossing_solves(self.mesh)  # every frame's offsets are done
        return DetailSequence(
            psi_f=None, objective=self.objective, status="optimal", iterations=0,
            legalization=legal,
        )  # fmt: skip


class CGDetailInterpolator(DetailInterpolator):
    """Eq. 8 by conjugate gradients on the stacked normal equations (the paper)."""

    name: ClassVar[str] = "cg"
    mesh_factors: ClassVar[tuple[str, ...]] = ("face_laplacian",)
    Options: ClassVar[type[BaseModel]] = CGDetailOptions
    options: CGDetailOptions
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper", "iterative"})

    def interpolate(self, mesh: TriMesh, problem: DetailProblem) -> DetailSequence:
        """Smoothest-in-time detail function by CG.

        Raises
        ------
        SolverError
            CG did not reach ``tol``.
        """
        o = self.options

        def inner(g: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> tuple[np.ndarray, int]:
            n = g.shape[0] - 1
            return _cg(mesh, g, e0, e1, n, mesh.n_face_groups, o.tol, o.max_iter, o.preconditioner)

        return detail_sequence(mesh, problem, inner, self.options, self.name)


def _empty_legal() -> dict:
    """The legalisation report of a stream before its first block."""
    return {
        "corrected_frames": [], "failed_frames": [], "max_rotation_before": 0.0,
        "max_rotation_after": 0.0, "max_correction": 0.0,
        "qp_solves": {"active_set": 0, "interior_point": 0, "infeasible": 0},
    }  # fmt: skip


def _steps(theta: np.ndarray) -> float:
    """Eq. 8's ``½ Σ_k ‖θ^k − θ^{k−1}‖²`` from every frame's rotations on the interior
    edges ``(n+1, |E_int|)`` (:func:`~polarinterp.numerics.legalize.interior_rotation`),
    one step at a time as the stream sums them (:meth:`ClosedDetailStream._accumulate`;
    no ``(n, |E_int|)`` temporary)."""
    total = 0.0
    for k in range(1, theta.shape[0]):
        total += float(((theta[k] - theta[k - 1]) ** 2).sum())
    return 0.5 * total


def _same_row(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two rows are the same bits (``-0.0`` and ``0.0`` apart)."""
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def _solve_runs(
    mesh: TriMesh, g: np.ndarray, last: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """``β = (d1_r d1_rᵀ)⁻¹ d1_r gᵀ`` ``(|F_r|, k)`` for connections ``g`` ``(k, |E|)``.

    One solve per run of bit-identical consecutive rows (frames whose smooth connection
    does not change: no singularity moves, and eq. 6 solves once per distinct frame of
    indices), shared by the run's frames; ``last`` ``(row, β)``: the row before ``g[0]``
    and its solution, which a run continued from it shares. Without a repeated row, one
    solve of every row, as before (the right-hand sides ``d1_r gᵀ`` by one product per
    row, :func:`~polarinterp.numerics.rows.rows_product`: the values of
    ``d1_r @ g.T`` without its copy of the rows into C order). A shared column is the
    solve of that column alone or among fewer others: the same to rounding.
    """
    k = g.shape[0]
    starts: list[int] = []
    run = np.empty(k, dtype=np.int64)  # −1: last's run
    ref = None if last is None else last[0]
    for i in range(k):
        if ref is None or not _same_row(g[i], ref):
            starts.append(i)
            ref = g[i]
        run[i] = len(starts) - 1 if starts else -1
    fac = mesh.face_laplacian_factor
    if len(starts) == k:  # nothing repeats
        return fac.solve(rows_product(mesh.d1_reduced, g).T)
    cols = fac.solve(rows_product(mesh.d1_reduced, g[starts]).T) if starts else None
    parts = [c for c in (cols, None if last is None else last[1][:, None]) if c is not None]
    return np.concatenate(parts, axis=1)[:, run]  # last's column is the last one


def _reduced(mesh: TriMesh, psi_f: np.ndarray) -> np.ndarray:
    """Reduced face values (mean over each face group) ``(|F_r|,)``."""
    cnt = np.bincount(mesh.face_group, minlength=mesh.n_face_groups)
    return np.bincount(mesh.face_group, weights=psi_f, minlength=mesh.n_face_groups) / cnt


def _cg(
    mesh: TriMesh,
    g: np.ndarray,
    e0: np.ndarray,
    e1: np.ndarray,
    n: int,
    nr: int,
    tol: float,
    max_iter: int | None,
    preconditioner: bool,
) -> tuple[np.ndarray, int]:
    """The paper's CG on the stacked normal equations; reduced ``ψ_f`` ``(|F_r|, n−1)``."""
    d1r = mesh.d1_reduced
    A1 = (d1r @ d1r.T).tocsr()
    k = n - 1
    gg = g.T.copy()  # (|E|, n+1); the fixed ends carry their detail part
    gg[:, 0] += d1r.T @ e0
    gg[:, n] += d1r.T @ e1
    Lg = 2.0 * gg[:, 1:n] - gg[:, :-2] - gg[:, 2:]
    b = -(d1r @ Lg)  # (|F_r|, n−1)

    def mv(x: np.ndarray) -> np.ndarray:
        X = x.reshape(nr, k, order="F")
        Y = 2.0 * X
        Y[:, 1:] -= X[:, :-1]
        Y[:, :-1] -= X[:, 1:]
        return (A1 @ Y).ravel(order="F")

    op = spla.LinearOperator((nr * k, nr * k), matvec=mv, dtype=float)
    M = None
    kind = {True: "block", False: "none"}.get(preconditioner, preconditioner)  # type: ignore[call-overload]
    if kind != "none":
        fac = mesh.face_laplacian_factor
        if kind == "kronecker":  # (L_t ⊗ A1)⁻¹ = L_t⁻¹ ⊗ A1⁻¹ (L_t = tridiag(−1, 2, −1))
            Lt = 2.0 * np.eye(k) - np.eye(k, k=1) - np.eye(k, k=-1)
            Lt_inv = np.linalg.inv(Lt) if k else Lt

            def pc(x: np.ndarray) -> np.ndarray:
                X = x.reshape(nr, k, order="F")
                return (fac.solve(X, refine=0) @ Lt_inv).ravel(order="F")

        else:

            def pc(x: np.ndarray) -> np.ndarray:
                X = x.reshape(nr, k, order="F")
                return (0.5 * fac.solve(X, refine=0)).ravel(order="F")  # CG preconditioner

        M = spla.LinearOperator((nr * k, nr * k), matvec=pc, dtype=float)
    count = [0]

    def cb(_x: np.ndarray) -> None:
        count[0] += 1

    x, info = spla.cg(
        op,
        b.ravel(order="F"),
        rtol=tol,
        atol=0.0,
        maxiter=max_iter or 20 * nr * k,
        M=M,
        callback=cb,
    )
    if info != 0:
        raise SolverError(f"detail CG (eq. 8) did not converge (info={info}, tol={tol:.1e})")
    return x.reshape(nr, k, order="F"), count[0]
