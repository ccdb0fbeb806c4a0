r"""Curvature splatting (§6.1–6.2): indices dragged along geodesics.

For every nonzero :math:`T_{ij}` of the matching, :math:`T_{ij}` units of index move
from site ``i`` to site ``j`` along the vertex path between them at constant speed (by
arc length) and are snapped to the path vertex nearest (in arc length) to the exact
position. At every frame a unit sitting on an interior vertex adds to that vertex's
prescribed index; sitting on a boundary vertex (a path that touches the boundary, or
the loop end of a path) it adds to that loop's *budget* :math:`r_b`.

Timing (option ``loop_times = (τ₁, τ₂)``, the paper's ``(1/4, 3/4)``):

* vertex → vertex: travel during ``[0, 1]``;
* loop → vertex: in the loop's budget before ``τ₁``, travel during ``[τ₁, 1]``;
* vertex → loop: travel during ``[0, τ₂]``, in the target loop's budget after;
* loop → other loop: budget of the first before ``τ₁``, travel ``[τ₁, τ₂]``, budget of
  the second after;
* loop → same loop: in the budget at all times.

``loop_times=None`` is ``(0, 1)`` (no waiting). Frames 0 and n carry exactly the
keyframes' indices.

Besides the snapped indices, every travelling unit records how far its exact position
lies from its snapped vertex along the current edge (``Splat.sub_edge``, see
:mod:`polarinterp.pipeline.subedge`), so that later stages can move the field
continuously between snaps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.pipeline.geodesics import Site, SiteGeodesics
from polarinterp.pipeline.matching import Matching
from polarinterp.pipeline.subedge import sub_edge_position

__all__ = ["Splat", "splat", "stack_infeasible"]

TWO_PI = 2.0 * np.pi


@dataclass
class Splat:
    """Prescribed index numerators per frame.

    Attributes
    ----------
    times : (n+1,) float
        ``k/n``.
    vertex : (n+1, |V|) int64
        Interior-vertex index numerators (0 on boundary vertices).
    budget : (n+1, |B|) int64
        Loop budgets ``r_b`` (index numerators; the curvature is ``2π r_b / N``).
    paths : list of (source, target, amount, path) tuples
        The vertex paths used.
    sub_edge : (n+1, |E|) sparse float, optional
        Sub-edge flow per frame: index numerators × the signed fraction of an edge
        (canonical direction) from each travelling unit's snapped vertex to its exact
        position (:mod:`polarinterp.pipeline.subedge`); ``None``: not recorded.
    """

    times: np.ndarray
    vertex: np.ndarray
    budget: np.ndarray
    paths: list[tuple[Site, Site, int, np.ndarray]]
    sub_edge: sp.csr_matrix | None = None

    @property
    def n(self) -> int:
        return int(self.times.shape[0]) - 1

    def index_sums(self) -> np.ndarray:
        """``(n+1,)`` ``Σ I_v + Σ r_b`` per frame (``N χ`` when consistent)."""
        return self.vertex.sum(axis=1) + self.budget.sum(axis=1)


def _window(a: Site, b: Site, loop_times: tuple[float, float]) -> tuple[float, float]:
    t1, t2 = loop_times
    la, lb = a[0] == "loop", b[0] == "loop"
    return (t1 if la else 0.0, t2 if lb else 1.0)


def splat(
    mesh: TriMesh,
    matching: Matching,
    n: int,
    *,
    loop_times: tuple[float, float] | None = (0.25, 0.75),
    geodesics: SiteGeodesics | None = None,
    spread: bool | str = False,
    generator_indices: tuple[np.ndarray, np.ndarray] | None = None,
    generator_changes: str = "jump",
    N: int | None = None,
) -> Splat:
    """Place the matched indices at every frame (§6.1–6.2).

    Parameters
    ----------
    mesh : TriMesh
    matching : Matching
    n : int
        Number of intervals; frames ``k = 0..n`` at ``t_k = k/n``.
    loop_times : (τ₁, τ₂) or None
        When a loop's index starts to leave / finishes arriving (see module notes).
    geodesics : SiteGeodesics, optional
        Default: the one the matching used, else edge Dijkstra.
    spread : bool or "auto"
        In the frames ``1..n−1``, move the excess of a vertex holding more than one unit
        of one sign (paths that overlap) to the nearest interior vertices whose closed
        one-ring is free of singularities, one unit each, so that principal matching can
        resolve every singularity. ``"auto"``: only where the stacked index cannot be
        held at all (:func:`stack_infeasible`; elsewhere the detail interpolators'
        legalisation keeps it, and the field stays continuous in time: a spread unit
        jumps to its vertex and back). Off by default: the paper snaps only.
    generator_indices : ((2g,), (2g,)) int, optional
        The keyframes' generator index numerators ``I^0, I^n`` (needed by
        ``generator_changes="pair"``).
    generator_changes : {"jump", "pair"}
        ``"jump"``: the transfers only (eq. 7 makes any change the keyframes force in one
        frame); ``"pair"``: add the ``±1`` pairs of
        :func:`polarinterp.pipeline.handle_pairs.handle_pairs` that make every forced
        generator change continuous (frames ``1..n−1``; their half-loops follow the
        transfers in ``paths``).

    Returns
    -------
    Splat

    Raises
    ------
    InputError
        Bad ``n``, ``loop_times`` or ``generator_changes``; ``"pair"`` without
        ``generator_indices``.
    TopologyError
        ``"pair"`` and a forced change no loop can realise.
    """
    if int(n) != n or n < 1:
        raise InputError(f"the number of frame intervals n must be an integer >= 1, got {n!r}")
    lt = (0.0, 1.0) if loop_times is None else (float(loop_times[0]), float(loop_times[1]))
    if not 0.0 <= lt[0] < lt[1] <= 1.0:
        raise InputError(f"loop_times must satisfy 0 <= τ1 < τ2 <= 1, got {loop_times!r}")
    if spread not in (True, False, "auto"):
        raise InputError(f"spread must be true, false or 'auto', got {spread!r}")
    if spread == "auto" and N is None:
        raise InputError("spread='auto' needs the symmetry order N")
    if generator_changes not in ("jump", "pair"):
        raise InputError(
            f"unknown generator_changes {generator_changes!r} (choose jump, pair)"
        )
    sg = geodesics or matching.extra.get("site_geodesics") or SiteGeodesics(mesh)
    times = np.arange(n + 1) / n
    nV, nB = mesh.n_vertices, mesh.n_boundary_loops
    vertex = np.zeros((n + 1, nV), dtype=np.int64)
    budget = np.zeros((n + 1, nB), dtype=np.int64)
    paths: list[tuple[Site, Site, int, np.ndarray]] = []
    flows: list[tuple[int, int, float, int]] = []  # (frame, edge, flow, snapped vertex)
    for a, b, amount in matching.transfers():
        if a == b and a[0] == "loop":
            budget[:, a[1]] += amount
            paths.append((a, b, amount, np.zeros(0, dtype=np.int64)))
            continue
        path = sg.path(a, b)
        paths.append((a, b, amount, path))
        _place(mesh, times, a, b, amount, path, lt, vertex, budget, flows)
    if generator_changes == "pair" and mesh.genus > 0 and n >= 2:
        if generator_indices is None:
            raise InputError("generator_changes 'pair' needs the keyframes' generator indices")
        for a, b, amount, path in _pair_transfers(mesh, vertex, budget, generator_indices):
            paths.append((a, b, amount, path))
            _place(mesh, times, a, b, amount, path, (0.0, 1.0), vertex, budget, flows)
    moved: set[tuple[int, int]] = set()
    if spread:
        previous: list[tuple[int, int]] = []
        for k in range(1, n):
            before = vertex[k].copy()
            previous = _spread_frame(
                mesh, vertex[k], previous, only_infeasible=spread == "auto", N=N
            )
            moved.update((k, int(v)) for v in np.flatnonzero(before != vertex[k]))
    kept = [f for f in flows if (f[0], f[3]) not in moved]  # spread units sit elsewhere
    sub_edge = sp.csr_matrix(
        (
            np.array([f[2] for f in kept], dtype=float),
            (
                np.array([f[0] for f in kept], dtype=np.int64),
                np.array([f[1] for f in kept], dtype=np.int64),
            ),
        ),
        shape=(n + 1, mesh.n_edges),
    )
    return Splat(times, vertex, budget, paths, sub_edge)


def _place(
    mesh: TriMesh,
    times: np.ndarray,
    a: Site,
    b: Site,
    amount: int,
    path: np.ndarray,
    lt: tuple[float, float],
    vertex: np.ndarray,
    budget: np.ndarray,
    flows: list[tuple[int, int, float, int]],
) -> None:
    """Add one transfer's index to every frame (in place), recording its sub-edge flow."""
    n = times.size - 1
    vloop = mesh.topology.vertex_loop
    seg = np.linalg.norm(np.diff(mesh.V[path], axis=0), axis=1) if path.size > 1 else []
    s = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(s[-1])
    ta, tb = _window(a, b, lt)
    for k, t in enumerate(times):
        if k == 0:
            where: tuple[str, int] | int = a if a[0] == "loop" else int(path[0])
        elif k == n:
            where = b if b[0] == "loop" else int(path[-1])
        elif t < ta and a[0] == "loop":
            where = a
        elif t > tb and b[0] == "loop":
            where = b
        else:
            u = min(max((t - ta) / (tb - ta), 0.0), 1.0)
            where, edge, f = sub_edge_position(mesh, path, s, u * length)
            if edge >= 0 and vloop[where] < 0:
                flows.append((k, edge, amount * f, where))
        if isinstance(where, tuple):
            budget[k, where[1]] += amount
        elif vloop[where] >= 0:
            budget[k, vloop[where]] += amount
        else:
            vertex[k, where] += amount


def _pair_transfers(
    mesh: TriMesh,
    vertex: np.ndarray,
    budget: np.ndarray,
    generator_indices: tuple[np.ndarray, np.ndarray],
) -> list[tuple[Site, Site, int, np.ndarray]]:
    """The ``±1`` half-loop transfers that make the forced generator changes continuous."""
    from polarinterp.pipeline.crossings import generator_crossings
    from polarinterp.pipeline.handle_pairs import handle_pairs

    I0 = np.asarray(generator_indices[0], dtype=np.int64).ravel()
    I1 = np.asarray(generator_indices[1], dtype=np.int64).ravel()
    C = generator_crossings(mesh, vertex, budget)
    occupied = np.any(vertex != 0, axis=0)
    out: list[tuple[Site, Site, int, np.ndarray]] = []
    for pair in handle_pairs(mesh, I1 - I0 - C[-1], occupied):
        a, b = ("vertex", int(pair.forward[0])), ("vertex", int(pair.forward[-1]))
        out.append((a, b, 1, pair.forward))
        out.append((a, b, -1, pair.backward))
    return out


#: Admissible free vertices considered per excess unit when spreading (nearest first).
SPREAD_CANDIDATES = 12


#: Share of ``π/N`` a legal edge rotation may reach (the legalisation's default margin).
STACK_MARGIN = 0.05


def stack_infeasible(mesh: TriMesh, N: int, I: np.ndarray) -> np.ndarray:
    r"""Vertices whose index no legal connection can hold.

    Principal matching sees index :math:`I_v` at ``v`` only if the circulation
    :math:`2π I_v/N - \bar K_v` is a sum of one rotation per interior edge at ``v``,
    each below :math:`π/N`: a necessary condition is
    :math:`|2π I_v/N - \bar K_v| < (1 - \text{margin})\, \deg_{int}(v)\, π/N`.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    I : (|V|,) int
        Index numerators of one frame.

    Returns
    -------
    (|V|,) bool
        ``True`` at interior vertices with ``|I_v| > 1`` that fail the condition.
    """
    deg = mesh.cached(
        "splatting.interior_degree",
        lambda: np.bincount(
            mesh.topology.edges[mesh.interior_edges].ravel(), minlength=mesh.n_vertices
        ),
    )
    circ = np.abs(TWO_PI * np.asarray(I, dtype=float) / N - mesh.angle_defect)
    bound = (1.0 - STACK_MARGIN) * deg * np.pi / N
    return (np.abs(I) > 1) & mesh.interior_vertices & (circ >= bound)


def _spread_frame(
    mesh: TriMesh,
    I: np.ndarray,
    previous: list[tuple[int, int]] | None = None,
    *,
    only_infeasible: bool = False,
    N: int | None = None,
) -> list[tuple[int, int]]:
    """Split every ``|I_v| > 1`` into unit singularities on nearby free vertices (in place).

    A free vertex is interior with a closed one-ring free of singularities. Each excess
    unit goes to the free vertex nearest (in space) to where a unit of the same sign
    was spread in the previous frame, among the :data:`SPREAD_CANDIDATES` free vertices
    nearest to the crowded one (breadth first), so that spread units stay put or move
    by about an edge per frame instead of jumping to whichever vertex is free first;
    without such a unit, the first free vertex is used.

    Parameters
    ----------
    mesh : TriMesh
    I : (|V|,) int64
        Index numerators of one frame (modified).
    previous : list of (vertex, sign), optional
        The previous frame's spread units (this function's return value).
    only_infeasible : bool
        Split only the vertices of :func:`stack_infeasible` (needs ``N``).
    N : int, optional

    Returns
    -------
    list of (vertex, sign)
        Where this frame's excess units went.
    """
    from scipy.sparse.csgraph import breadth_first_order

    placed: list[tuple[int, int]] = []
    if only_infeasible:
        if N is None:
            raise InputError("spreading only infeasible stacks needs the symmetry order N")
        crowded = np.flatnonzero(stack_infeasible(mesh, N, I))
    else:
        crowded = np.flatnonzero(np.abs(I) > 1)
    if crowded.size == 0:
        return placed
    A = mesh.vertex_adjacency
    inner = mesh.interior_vertices
    pool = list(previous or [])
    for v in crowded:
        excess = int(abs(I[v])) - 1
        sign = int(np.sign(I[v]))
        I[v] = sign
        order = breadth_first_order(A, int(v), directed=False, return_predecessors=False)
        while excess:
            free: list[int] = []
            for u in order[1:]:
                ring = A.indices[A.indptr[u] : A.indptr[u + 1]]
                if inner[u] and I[u] == 0 and not np.any(I[ring]) and inner[ring].all():
                    free.append(int(u))
                    if len(free) == SPREAD_CANDIDATES:
                        break
            if not free:  # no free vertex left: keep the rest where it was
                I[v] += sign * excess
                break
            same = [i for i, (_, s) in enumerate(pool) if s == sign]
            pick = free[0]
            if same:
                X = mesh.V[np.array(free)]
                P = mesh.V[np.array([pool[i][0] for i in same])]
                d = np.linalg.norm(X[:, None, :] - P[None, :, :], axis=2)
                fi, pi = np.unravel_index(int(np.argmin(d)), d.shape)
                pick = free[fi]
                pool.pop(same[pi])
            I[pick] = sign
            placed.append((pick, sign))
            excess -= 1
    return placed
