r"""Singularities between vertices: the sub-edge part of their motion (§6.1, §8).

Splatting snaps a travelling index to the path vertex nearest to its exact position, so
on its own the field would move in jumps, one per edge the singularity crosses, and
stand still in between. The jump is not topological noise: with the singularity moved
from ``p`` to ``q`` over edge ``e`` (and the generator integers following the
crossings), the smooth connection changes by
:math:`\tfrac{2π}{N} a σ χ_e + d_1^⊤ b` (``a`` the index numerator, ``σ = d_0[e, q]``,
:math:`χ_e` the dual edge's indicator): the integer part only moves principal matching's
branch, and after eq. 8's least-squares split
(:mod:`polarinterp.plugins.detail_interpolator`) the field changes by the face rotation
:math:`\tfrac{2π}{N} a σ\, β_e`, :math:`β_e = (d_{1r} d_{1r}^⊤)^{-1} d_{1r} χ_e`.

That rotation is a detail function, so it can be spread over the frames the singularity
takes to cross the edge: a unit at fraction ``μ ∈ [−½, ½]`` of edge ``e`` away from its
snapped vertex (the *sub-edge flow* ``w = μ a σ`` on ``e``) adds
:math:`ψ_f \mathrel{+}= -\tfrac{2π}{N} w\, β_e` (the reconstruction turns face ``f`` by
:math:`-ψ_f(f)`). At ``μ = ±½`` the two snapped descriptions give the same field, so the
sequence is continuous where the snap changes vertex; the detail interpolators then keep
every frame legal (:mod:`polarinterp.numerics.legalize`); a frame the legalisation
cannot fix with its offsets is tried again without them (:func:`legalize_with_offsets`).
An edge from a boundary loop to an interior vertex carries flow like any other: a unit
entering or leaving a loop is, between the two, partly in the loop's budget and partly
at the vertex (edges with both ends on loops carry none: the index is in a budget at
both ends). Eq. 6 itself chooses the boundary curvature for the exact positions too
(``plugins/boundary_optimizer.py``,
:func:`~polarinterp.plugins.boundary_optimizer.potentials`), the loop's share of such a
unit included; the potentials it returns keep the snapped, integral budgets, the
remainder at the edge's boundary vertex, as an interior snap keeps it at the snapped
vertex.

The rotation a crossing of edge ``e`` causes, :math:`\tfrac{2π}{N} β_e`, depends on the
mesh's connectivity, not on the edge's length: crossing a short edge turns the field as
much as crossing a long one. A unit moving at constant speed by arc length therefore
turns the field by up to several times more per frame where the edges are short or
their :math:`β_e` large (measured on rockerarm: a −1 crossing two edges of 0.38 and 0.76
times the mean length, whose rotations are among the largest of its path, turned the
field 6 times faster than on the edges before). :func:`crossing_rotation` measures
:math:`β_e` per edge (mean over faces, as the spike ratio), so the splatter can move
every unit at constant speed in the field's own measure (its option ``pace: field``).

Used by the splatter (:func:`sub_edge_position`, :func:`crossing_rotation`), the runner
(:func:`detail_offsets`, turned into ``DetailProblem.offsets``) and the detail
interpolators (:func:`legalize_with_offsets`). Positions, the crossing rotations
:math:`β_e` (kept once solved, :class:`CrossingSolves`), the offsets summed from them and
their legalisation are the one concept of a singularity between vertices, hence one
module.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.numerics.legalize import (
    LegalizeResult,
    WarmStart,
    excess_of,
    interior_rotation,
    legalize_detail,
)

__all__ = [
    "CrossingSolves",
    "crossing_rotation",
    "crossing_solves",
    "detail_offsets",
    "legalize_with_offsets",
    "path_edges",
    "release_crossing_solves",
    "sub_edge_position",
    "sub_edge_positions",
]

TWO_PI = 2.0 * np.pi
#: Working memory of one block of :func:`crossing_rotation` (bytes per dense
#: ``(|F|, block)`` array; a few exist at once): 1 MiB, so that it stays below what the
#: rest of a run holds on any mesh (the solves are per column whatever the block).
CROSSING_BLOCK_BYTES = 1 << 20
#: The columns of :func:`crossing_rotation` are solved at once and kept for the detail
#: offsets (:class:`CrossingSolves`) while they take at most this many bytes: 32 MiB,
#: what the splatter's ``PACE_WORK`` budget of solves amounts to on any mesh.
CROSSING_KEEP_BYTES = 1 << 25
#: A frame whose offset puts an edge's rotation above this many times ``π/N`` (and above
#: its snapped field's) starts legalisation from the snapped field. The crowded pairs
#: being created on chinese_lion reach 3.4 (legalising them from their offsets took
#: whole-mesh QPs: minutes per frame). Plain units half-way across an edge reach 2.1 (a
#: ±1 pair travelling on the built-in torus, N = 1): at 1.5 a third of that run's frames
#: lost their offset and the field stuttered (spike ratio 2.5–4.1); at 3 none does, and
#: chinese_lion at n = 50 keeps every frame as prescribed in 4 s (6 frames dropped).
UPFRONT_EXCESS = 3.0


def sub_edge_position(
    mesh: TriMesh, path: np.ndarray, arc: np.ndarray, position: float
) -> tuple[int, int, float]:
    """Snapped vertex and sub-edge displacement of a point on a vertex path.

    Parameters
    ----------
    mesh : TriMesh
    path : (m,) int
        Vertex path (``m ≥ 1``).
    arc : (m,) float
        Cumulative arc length at each path vertex (``arc[0] = 0``).
    position : float
        Arc length of the exact position, in ``[0, arc[-1]]``.

    Returns
    -------
    vertex : int
        The path vertex nearest in arc length (the splatter's snap).
    edge : int
        The mesh edge the exact position lies on (``-1`` at a vertex, on a one-vertex
        path, or when both its ends are on boundary loops: index there is in a loop's
        budget either way).
    flow : float
        ``μ σ``: the signed fraction of ``edge`` from ``vertex`` to the exact position,
        in the edge's canonical direction (``|μ| ≤ ½``; multiply by the index numerator
        for the sub-edge flow).
    """
    v, e, f = sub_edge_positions(mesh, path, arc, np.array([float(position)]))
    return int(v[0]), int(e[0]), float(f[0])


def sub_edge_positions(
    mesh: TriMesh, path: np.ndarray, arc: np.ndarray, positions: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`sub_edge_position` for many positions on one path at once.

    Parameters
    ----------
    mesh : TriMesh
    path : (m,) int
        Vertex path (``m ≥ 1``).
    arc : (m,) float
        Cumulative arc length at each path vertex (``arc[0] = 0``).
    positions : (k,) float
        Arc lengths of the exact positions, in ``[0, arc[-1]]``.

    Returns
    -------
    vertex : (k,) int64
    edge : (k,) int64
    flow : (k,) float
        Per position, as :func:`sub_edge_position` returns them.
    """
    path = np.asarray(path, dtype=np.int64)
    arc = np.asarray(arc, dtype=float)
    pos = np.asarray(positions, dtype=float).reshape(-1)
    snap = np.abs(arc[None, :] - pos[:, None]).argmin(axis=1)
    vertex = path[snap]
    edge = np.full(pos.shape, -1, dtype=np.int64)
    flow = np.zeros(pos.shape)
    if path.size < 2 or pos.size == 0:
        return vertex, edge, flow
    j = np.clip(np.searchsorted(arc, pos, side="right") - 1, 0, path.size - 2)
    length = arc[j + 1] - arc[j]
    ok = length > 0.0
    lam = np.clip((pos - arc[j]) / np.where(ok, length, 1.0), 0.0, 1.0)
    mu = np.where(snap == j, lam, lam - 1.0)  # from the snapped vertex towards the point
    p, q = path[j], path[j + 1]
    vloop = mesh.topology.vertex_loop
    # not along one loop (a chord joining two loops carries flow: between its ends the
    # unit is partly in each loop's budget, eq. 6's loop share moves it continuously)
    ok &= (mu != 0.0) & (p != q) & ((vloop[p] < 0) | (vloop[p] != vloop[q]))
    if ok.any():
        p, q = p[ok], q[ok]
        edge[ok] = _edges_of(mesh, p, q)
        flow[ok] = mu[ok] * np.where(q > p, 1.0, -1.0)  # σ = d0[edge, q] (a < b canonical)
    return vertex, edge, flow


def _edges_of(mesh: TriMesh, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The mesh edges joining vertices ``a[i]`` and ``b[i]`` (cached sorted keys)."""

    def build() -> tuple[np.ndarray, np.ndarray]:
        E = mesh.topology.edges
        key = E[:, 0].astype(np.int64) * mesh.n_vertices + E[:, 1]
        order = np.argsort(key, kind="stable")
        return key[order], order

    keys, order = mesh.cached("subedge.edge_keys", build)
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    k = np.minimum(a, b) * mesh.n_vertices + np.maximum(a, b)
    i = np.minimum(np.searchsorted(keys, k), keys.size - 1)
    bad = keys[i] != k
    if bad.any():
        w = int(np.flatnonzero(bad)[0])
        raise ValueError(f"vertices {int(a[w])} and {int(b[w])} are not joined by an edge")
    return order[i].astype(np.int64)


def path_edges(mesh: TriMesh, path: np.ndarray) -> np.ndarray:
    """The mesh edges joining consecutive vertices of a vertex path.

    Parameters
    ----------
    mesh : TriMesh
    path : (m,) int
        Consecutive vertices joined by edges (a repeated vertex is allowed).

    Returns
    -------
    (m−1,) int64
        Edge of each step, ``-1`` where the path stays on a vertex.

    Raises
    ------
    ValueError
        Two consecutive distinct vertices that no edge joins.
    """
    p = np.asarray(path, dtype=np.int64)
    out = np.full(max(p.size - 1, 0), -1, dtype=np.int64)
    if out.size:
        step = np.flatnonzero(p[:-1] != p[1:])
        if step.size:
            out[step] = _edges_of(mesh, p[step], p[step + 1])
    return out


class CrossingSolves:
    """The face rotations ``β_e = (d1r d1rᵀ)⁻¹ d1r χ_e`` of the edges solved last (per mesh).

    :func:`crossing_rotation` solves one column per path edge; the sub-edge offsets of
    the same paths (:func:`detail_offsets`) are linear combinations of those columns, so
    they are kept when the face Laplacian's factor is direct (up to
    :data:`CROSSING_KEEP_BYTES`; an iterative backend's unrefined columns are not), and
    the offsets of a frame whose flows all lie on kept edges are that combination
    instead of another solve. ``β_e``
    depends on the mesh alone, so a kept column is never stale; the detail
    interpolators release them when a segment's detail functions are done
    (:func:`release_crossing_solves`), so they cost at most
    :data:`CROSSING_KEEP_BYTES` from the splatter to the end of eq. 8.

    Attributes
    ----------
    edges : (k,) int64
        Sorted edge ids.
    rows : (k, |F_r|) float
        Their ``β_e`` (reduced faces), one per row (C order: the offsets are sparse
        combinations of rows).
    """

    def __init__(self) -> None:
        self.edges = np.zeros(0, dtype=np.int64)
        self.rows = np.zeros((0, 0))

    def find(self, edges: np.ndarray) -> np.ndarray:
        """Column of each of ``edges`` (``-1`` where not kept)."""
        if self.edges.size == 0:
            return np.full(edges.shape, -1, dtype=np.int64)
        i = np.minimum(np.searchsorted(self.edges, edges), self.edges.size - 1)
        return np.where(self.edges[i] == edges, i, -1)

    def keep(self, edges: np.ndarray, rows: np.ndarray) -> None:
        """Add ``β_e`` rows ``(k, |F_r|)`` (replacing the kept ones when both would exceed
        the budget)."""
        if rows.size * 8 > CROSSING_KEEP_BYTES:
            return
        if (self.rows.size + rows.size) * 8 > CROSSING_KEEP_BYTES or self.edges.size == 0:
            all_e, all_r = edges, rows
        else:
            all_e = np.concatenate([self.edges, edges])
            all_r = np.concatenate([self.rows, rows], axis=0)
        all_e = np.asarray(all_e, dtype=np.int64)
        if np.all(all_e[1:] > all_e[:-1]):  # sorted already (one call's): no copy
            self.edges, self.rows = all_e, np.ascontiguousarray(all_r)
            return
        order = np.argsort(all_e, kind="stable")
        self.edges = all_e[order]
        self.rows = np.ascontiguousarray(all_r[order])


def crossing_solves(mesh: TriMesh) -> CrossingSolves:
    """The mesh's :class:`CrossingSolves` (empty until :func:`crossing_rotation` runs)."""
    return mesh.cached("subedge.crossing_solves", CrossingSolves)


def release_crossing_solves(mesh: TriMesh) -> None:
    """Drop the kept columns (the detail interpolators call it when a segment's detail
    functions are done: its offsets are all computed)."""
    kept = crossing_solves(mesh)
    kept.edges, kept.rows = np.zeros(0, dtype=np.int64), np.zeros((0, 0))


def crossing_rotation(mesh: TriMesh, edges: np.ndarray) -> np.ndarray:
    r"""How far the field turns when one unit of index crosses each edge (per ``2π/N``).

    The crossing of edge ``e`` turns face ``f`` by :math:`\tfrac{2π}{N} a σ β_e(f)`
    (module notes); this is :math:`\operatorname{mean}_f |β_e(f) − \operatorname{median}
    β_e|` over all faces, the mean angle change of the spike ratio with the best global
    rotation (which the synchronisation takes) removed, for ``a = 1`` and ``N = 1``
    divided by ``2π``. One solve of the factorised face Laplacian per distinct edge not
    solved before (a pace: one back-substitution, ``refine=0``; with a direct factor
    :class:`CrossingSolves` keeps the columns for the detail offsets), in blocks of
    :data:`CROSSING_BLOCK_BYTES` per array.

    Parameters
    ----------
    mesh : TriMesh
    edges : (k,) int
        Edge ids (repeats are solved once).

    Returns
    -------
    (k,) float
        Non-negative; dimensionless (multiply by ``2π/N`` for radians).
    """
    e = np.asarray(edges, dtype=np.int64).ravel()
    out = np.zeros(e.size)
    if e.size == 0:
        return out
    uniq, inv = np.unique(e, return_inverse=True)
    size = np.empty(uniq.size)
    kept = crossing_solves(mesh)
    col = kept.find(uniq)
    have = col >= 0
    if have.any():
        size[have] = _deviation(mesh, kept.rows[col[have]])
    todo = np.flatnonzero(~have)
    nr = mesh.n_face_groups
    fac = mesh.face_laplacian_factor
    # kept only from a direct factor: an iterative one's unrefined columns are not the
    # offsets' checked solve (cg: 1e-8 relative)
    keep = fac.direct and todo.size * nr * 8 <= CROSSING_KEEP_BYTES
    # blocks of ~1 MiB: one solve of all columns was slower (the passes over a block
    # that does not fit in cache: lion's 162 columns 0.40 s against 0.27 s in blocks)
    block = max(1, CROSSING_BLOCK_BYTES // (8 * mesh.n_faces))
    solved = np.empty((todo.size, nr)) if keep else None  # the rows kept, filled in place
    # d1r χ_e is column e of d1r: sliced from its CSC form (the same doubles as the
    # product with the indicator matrix, without building one per block)
    d1c = mesh.cached("subedge.d1_reduced_csc", lambda: sp.csc_matrix(mesh.d1_reduced))
    for c0 in range(0, todo.size, block):
        chunk = uniq[todo[c0 : c0 + block]]
        rhs = d1c[:, chunk].toarray(order="C")  # (|F_r|, chunk)
        beta = np.asarray(fac.solve(rhs, refine=0))  # a pace
        if solved is not None:
            rows = solved[c0 : c0 + chunk.size]
            rows[:] = beta.T
        else:
            rows = np.ascontiguousarray(beta.T)  # (chunk, |F_r|)
        size[todo[c0 : c0 + chunk.size]] = _deviation(mesh, rows)
    if solved is not None and todo.size:
        kept.keep(uniq[todo], solved)
    return size[inv]


def _deviation(mesh: TriMesh, rows: np.ndarray) -> np.ndarray:
    """``mean_f |β(f) − median β|`` per row of reduced ``β`` ``(k, |F_r|)``, over faces.

    The median from one partition of a copy at ``h = ⌊|F|/2⌋`` (an even row's lower
    middle value is the largest of the ``h`` before it), the deviations in place: the
    same doubles as ``np.mean(np.abs(full − np.median(full)))`` (the median of two
    middle values is their mean, the mean over the unpartitioned row) at a quarter of
    its cost (lion, 162 rows of 16674 faces: its two partitions and three temporaries
    took 0.05 s).
    """
    full = rows[:, mesh.face_group]  # (k, |F|), a copy: the deviations go in place
    nf = full.shape[1]
    h = nf // 2
    part = full.copy()
    part.partition(h, axis=1)
    if nf % 2:
        med = part[:, h : h + 1]
    else:
        med = ((part[:, :h].max(axis=1) + part[:, h]) / 2.0)[:, None]
    full -= med
    np.abs(full, out=full)
    return full.mean(axis=1)


def detail_offsets(mesh: TriMesh, N: int, flow: sp.spmatrix | np.ndarray) -> np.ndarray:
    r"""Detail functions that place every travelling index at its exact position.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    flow : (n+1, |E|) sparse or dense float
        Sub-edge flow per frame (index numerators × signed edge fraction, canonical
        edge direction; :attr:`polarinterp.stages.CurvatureSchedule.sub_edge`).

    Returns
    -------
    (n+1, |F|) float
        :math:`-\tfrac{2π}{N} \sum_e w_e β_e` per frame, mean zero (``0`` in frames
        without flow), constant along each boundary loop like every detail function.
        When every flow edge's ``β_e`` is kept from the pace (:class:`CrossingSolves`)
        and the face Laplacian's factor is direct, that sum of kept columns: the same
        back-substitution as the solve's first step (identical on the torus with
        ``scipy-metis``), without the solve's backward-error check and refinement, which a
        verified direct factor skips too (:class:`~polarinterp.mesh.factor.PinnedFactor`).
        Else (an edge not kept, or an iterative backend, whose unrefined columns are
        only as close as its tolerance) one checked solve of the face Laplacian per
        frame with flow.
    """
    W = sp.csr_matrix(flow)
    out = np.zeros((W.shape[0], mesh.n_faces))
    rows = np.flatnonzero(np.diff(W.indptr))
    if rows.size == 0:
        return out
    Wr = W[rows]
    Wr.sort_indices()
    kept = crossing_solves(mesh)
    col = kept.find(Wr.indices)
    fac = mesh.face_laplacian_factor
    fg = mesh.face_group
    if fac.direct and np.all(col >= 0):  # Σ_e w_e β_e from the kept rows (a sparse combination)
        C = sp.csr_matrix((Wr.data, col, Wr.indptr), shape=(rows.size, kept.edges.size))
        full = np.asarray(C @ kept.rows)[:, fg]  # (k, |F|), F order (the gather's)
    else:
        rhs = mesh.d1_reduced @ Wr.T  # (|F_r|, k)
        beta = np.asarray(fac.solve(np.asarray(rhs.todense())))  # (|F_r|, k), C order
        same = mesh.cached(
            "subedge.face_group_identity",
            lambda: bool(fg.size == mesh.n_face_groups and np.array_equal(fg, np.arange(fg.size))),
        )  # every face its own group, in order: nothing to gather
        full = (beta if same else beta[fg]).T  # (k, |F|), F order
    _centred_rows(full, -(TWO_PI / N), out, rows)
    return out


def _centred_rows(full: np.ndarray, scale: float, out: np.ndarray, rows: np.ndarray) -> None:
    """``out[rows] = s − mean(s)`` per frame, ``s = scale · full``.

    ``full`` ``(k, |F|)``, F order (a temporary: scaled in place), so that each frame's
    mean sums its faces in order, as every earlier form of this expression did (the
    same bits); consecutive ``rows`` are written as one slice. With the solve's
    ``(|F_r|, k)`` solution viewed transposed (:func:`detail_offsets`), two passes over
    the frames instead of four.
    """
    full *= scale
    mean = full.mean(axis=1, keepdims=True)
    r0, r1 = int(rows[0]), int(rows[-1]) + 1
    if r1 - r0 == rows.size:  # consecutive frames: a slice
        np.subtract(full, mean, out=out[r0:r1])
    else:
        out[rows] = full - mean


def legalize_with_offsets(
    mesh: TriMesh,
    N: int,
    connection: np.ndarray | None,
    psi_f: np.ndarray,
    offsets: np.ndarray | None,
    *,
    margin: float = 0.05,
    rings: Sequence[int] = (2, 4, 8, 16),
    warm: WarmStart | None = None,
    theta_in: np.ndarray | None = None,
) -> tuple[LegalizeResult, list[int]]:
    """:func:`~polarinterp.numerics.legalize.legalize_detail`, falling back per frame.

    A frame whose connection the legalisation cannot make legal with its sub-edge offset
    (the field already half-way to the next vertex while principal matching must see the
    singularity on the snapped one, on a mesh where ``π/N`` leaves little room) gets the
    offset removed and is legalised again: that frame's field is then the snapped one. A
    frame whose offset makes it far less legal than its snapped field (an edge over
    :data:`UPFRONT_EXCESS` ``· π/N``, and more than without the offset) is given the
    snapped field before legalisation.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    connection : (n+1, |E|) float or None
        The smooth connection ``g^k`` (``None`` only with ``theta_in`` and no
        ``offsets``: it is then not read).
    psi_f : (n+1, |F|) float
        Detail functions including ``offsets``.
    offsets : (n+1, |F|) float or None
        What :func:`detail_offsets` added.
    margin : float
    rings : sequence of int
        Patch radii of :func:`~polarinterp.numerics.legalize.legalize_detail`.
    warm : WarmStart, optional
        Its active-set hint (updated in place; the optimum does not depend on it).
    theta_in : (n+1, |E_int|) float, optional
        :func:`~polarinterp.numerics.legalize.interior_rotation` of
        ``(connection, psi_f)`` when the caller has it (the same values; taken over and
        changed in place: ``result.theta_in`` is this array or a copy of it).

    Returns
    -------
    result : LegalizeResult
        Of the sequence returned (``corrected`` over both passes, ``failed`` of the
        second).
    dropped : list of int
        Frames whose offset was removed: ``result.psi_f`` holds them without it (a frame
        that fails again without its offset too is among them, and in ``failed``).
    """
    upfront: list[int] = []
    if connection is None and (theta_in is None or offsets is not None):
        raise InputError("legalize_with_offsets: connection is needed without theta_in "
                         "or with offsets")  # fmt: skip
    g = None if connection is None else np.asarray(connection, dtype=float)
    theta = interior_rotation(mesh, g, psi_f) if theta_in is None else theta_in
    if offsets is not None:
        assert g is not None
        # a frame the offset leaves further from legal than the snapped field (crowded
        # pairs being created or annihilated: their offsets add up on shared edges) starts
        # from the snapped field: legalising it from the offset would need a far larger
        # patch (measured: whole-mesh QPs, minutes per frame) for a field that principal
        # matching must anyway see at the snapped vertices
        off = np.asarray(offsets, dtype=float)
        moved = np.flatnonzero(np.abs(off).max(axis=1) > 0)
        if moved.size:
            p = np.asarray(psi_f)
            with_off = excess_of(N, theta[moved])
            far = moved[with_off > UPFRONT_EXCESS]  # only these can start from the snap
            if far.size:
                snapped = interior_rotation(mesh, g[far], p[far] - off[far])
                worse = with_off[with_off > UPFRONT_EXCESS] > excess_of(N, snapped)
                upfront = [int(k) for k in far[worse]]
                theta[far[worse]] = snapped[worse]
        if upfront:
            psi_f = np.array(psi_f, dtype=float, copy=True)
            psi_f[upfront] -= off[upfront]
    warm = WarmStart() if warm is None else warm
    first = legalize_detail(
        mesh, N, g, psi_f, margin=margin, rings=rings, warm=warm, theta_in=theta
    )
    if not first.failed or offsets is None:
        return first, upfront
    # only a failed frame that still has an offset is retried (not one dropped up front,
    # nor one whose offset row is zero: removing nothing changes nothing)
    off = np.asarray(offsets, dtype=float)
    failed = [k for k in sorted(set(first.failed) - set(upfront)) if np.any(off[k] != 0.0)]
    if not failed:
        return first, upfront
    assert g is not None  # offsets: the connection was given
    retry = np.array(first.psi_f, dtype=float, copy=True)
    retry[failed] -= off[failed]
    theta = first.theta_in  # of first's result; the retried rows' again
    assert theta is not None
    theta[failed] = interior_rotation(mesh, g[failed], retry[failed])
    second = legalize_detail(
        mesh, N, g, retry, margin=margin, rings=rings, warm=warm, theta_in=theta
    )
    second.corrected = sorted(set(first.corrected) | set(second.corrected))
    second.max_excess_before = max(first.max_excess_before, second.max_excess_before)
    second.max_correction = max(first.max_correction, second.max_correction)
    second.qp_active_set += first.qp_active_set
    second.qp_interior_point += first.qp_interior_point
    second.qp_infeasible += first.qp_infeasible
    # every retried frame is handed back without its offset (also one that fails again:
    # its field is then the snapped one's best attempt), so each is reported as dropped
    return second, sorted(set(upfront) | set(failed))

