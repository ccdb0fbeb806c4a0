r"""Splatter ``geodesic`` (§6.1–6.2): matched indices dragged along geodesic paths.

For every nonzero :math:`T_{ij}` of the matching, :math:`T_{ij}` units of index move
from site ``i`` to site ``j`` along the vertex path between them at constant speed and
are snapped to the path vertex nearest to the exact position. The speed is constant in
the measure of option ``pace``: ``field`` (default) weighs each edge of the path by how
far the field turns when a unit crosses it
(:func:`~polarinterp.numerics.subedge.crossing_rotation`), so a unit turns the field by
the same amount in every frame (within a budget of solves, :data:`PACE_WORK`; beyond it
the segment goes by arc length); ``arc`` is arc length (the paper). At every frame a unit
sitting on an interior vertex adds to that vertex's prescribed index; sitting on a
boundary vertex (a path that touches the boundary, or the loop end of a path) it adds to
that loop's *budget* :math:`r_b`.

Timing (option ``loop_times = (τ₁, τ₂)``, the paper's ``(1/4, 3/4)``):

* vertex → vertex: travel during ``[0, 1]``;
* loop → vertex: in the loop's budget before ``τ₁``, travel during ``[τ₁, 1]``;
* vertex → loop: travel during ``[0, τ₂]``, in the target loop's budget after;
* loop → other loop: budget of the first before ``τ₁``, travel ``[τ₁, τ₂]``, budget of
  the second after;
* loop → same loop: in the budget at all times.

``loop_times=None`` is ``(0, 1)`` (no waiting). Frames 0 and n carry exactly the
keyframes' indices.

Continuity in time (``docs/continuity.md``): every travelling unit also records how far
its exact position lies from its snapped vertex along the current edge
(``CurvatureSchedule.sub_edge``, :mod:`polarinterp.numerics.subedge`), so that eq. 6 and
8 move the field continuously between snaps; stacked index is spread only where no legal
connection can hold it (``spread: auto``, :func:`stack_infeasible`), each spread unit
near where it was in the previous frame; and ``generator_changes: pair`` adds ``±1``
pairs that make forced generator changes continuous
(:mod:`polarinterp.numerics.handle_pairs`).

One concept — where the matched index is in every frame (its snapped vertex at its pace,
its exact position between vertices, spread stacks, added pairs) — hence one module longer
than most: the four are decided together, frame by frame, for the same travelling units.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
import scipy.sparse as sp
from pydantic import BaseModel, ConfigDict, model_validator

from polarinterp.errors import InputError
from polarinterp.numerics.geodesics import Site, SiteGeodesics, site_geodesics
from polarinterp.numerics.handle_pairs import pair_transfers
from polarinterp.numerics.subedge import crossing_rotation, path_edges, sub_edge_positions
from polarinterp.stages.matcher import Sites
from polarinterp.stages.splatter import CurvatureSchedule, SplatProblem, Splatter

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["GeodesicSplatter", "GeodesicSplatterOptions", "splat", "stack_infeasible"]

TWO_PI = 2.0 * np.pi
#: Admissible free vertices considered per excess unit when spreading (nearest first).
SPREAD_CANDIDATES = 12
#: Share of ``π/N`` a legal edge rotation may reach (the legalisation's default margin).
STACK_MARGIN = 0.05
#: Bytes of breadth-first orders the spreading keeps across frames (one ``(|V|,)`` order
#: per crowded vertex): 32 MiB, 280 orders at chinese_lion's 30k vertices.
SPREAD_ORDER_BYTES = 1 << 25


class GeodesicSplatterOptions(BaseModel):
    """Options of ``geodesic``.

    Attributes
    ----------
    loop_times : (float, float) or None, default (0.25, 0.75)
        The paper's timing rule: loop → point transfers leave the loop's budget at
        ``τ1``, point → loop ones are absorbed at ``τ2`` (loop → loop travel during
        ``[τ1, τ2]``); ``None`` means ``(0, 1)`` (no waiting).
    spread : bool or "auto", default "auto"
        In the frames ``1..n-1``, split vertices holding more than one same-sign unit
        (overlapping paths) onto the nearest free interior vertices, so principal
        matching recovers every singularity: ``auto`` only where the stacked index
        cannot be held legally at all (elsewhere the detail interpolators' legalisation
        keeps it, and no unit jumps away and back); ``True`` everywhere; ``False`` snaps
        only (the paper).
    sub_edge : bool, default True
        Record where each travelling index is between its snapped vertex and the next
        (``CurvatureSchedule.sub_edge``), so the field moves continuously between snaps
        (``docs/continuity.md``); ``False``: the field changes only when a snap does
        (the paper).
    pace : {"field", "arc"}, default "field"
        What a travelling unit covers at constant speed: ``field``, the field's rotation
        (each path edge weighted by the rotation its crossing causes,
        :func:`~polarinterp.numerics.subedge.crossing_rotation`; one face-Laplacian solve
        per distinct path edge, kept for the detail offsets of the same paths, which
        then need no solve of their own), so the field turns evenly in time however long the
        edges are (``docs/continuity.md``); ``arc``, arc length (the paper). A segment
        whose paths have more distinct edges than :data:`PACE_WORK` allows goes by arc
        length; ``statuses[…].splatter.pace`` says which was used.
    generator_changes : {"jump", "pair"}, default "jump"
        When the keyframes' generator indices differ by more than the singularities'
        crossings of the cycles explain: ``jump`` leaves the change to the generator
        solver, which makes it once per cycle, in one frame (reported as
        ``forced_generator_changes`` and left out of the spike ratio); ``pair`` adds a
        ``±1`` pair per unit that travels once around the handle and annihilates, so the
        field stays continuous (more total variation, and on meshes crowded with
        singularities the legalisation may need long or fail).
    lanes : bool, default True
        A transfer to or from a boundary loop whose units could not stay together on its
        path (:func:`stack_infeasible` at a path vertex) travels in lanes: one path per
        unit, from (to) loop vertices :data:`LANE_SPACING` apart around the shortest
        connection, so each unit moves on its own, between vertices too, instead of as a
        stack spread anew every frame (which hopped: a ``−4/4`` leaving an annulus's loop
        turned the field 30× the median step in one step at ``n = 40``). ``False``: one
        path per plan entry (the paper).
    """

    model_config = ConfigDict(extra="forbid")

    loop_times: tuple[float, float] | None = (0.25, 0.75)
    spread: bool | Literal["auto"] = "auto"
    sub_edge: bool = True
    pace: Literal["field", "arc"] = "field"
    generator_changes: Literal["jump", "pair"] = "jump"
    lanes: bool = True

    @model_validator(mode="after")
    def _order(self) -> GeodesicSplatterOptions:
        if self.loop_times is not None:
            t1, t2 = self.loop_times
            if not 0.0 <= t1 < t2 <= 1.0:
                raise ValueError(f"loop_times must satisfy 0 <= t1 < t2 <= 1, got {t1}, {t2}")
        return self


class GeodesicSplatter(Splatter):
    """Indices move at constant speed along geodesic vertex paths, snapped to vertices."""

    name: ClassVar[str] = "geodesic"
    mesh_factors: ClassVar[tuple[str, ...]] = ("face_laplacian",)
    Options: ClassVar[type[BaseModel]] = GeodesicSplatterOptions
    options: GeodesicSplatterOptions
    backend_kind: ClassVar[str | None] = "geodesic"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"paths"})
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def splat(self, mesh: TriMesh, problem: SplatProblem) -> CurvatureSchedule:
        """Per-frame indices and loop budgets (see :class:`~polarinterp.stages.Splatter`).

        The vertex paths come from the stage's ``geodesic`` backend, prepared once per
        mesh and shared with the runner's matching costs
        (:func:`~polarinterp.numerics.geodesics.site_geodesics`); a backend without
        distance fields (``edge-flip``) gets its loop end points from shortest edge paths.

        Raises
        ------
        InputError
            ``times`` not uniform on ``[0, 1]`` (the paths are traversed at constant
            speed in frame numbers); ``generator_changes: pair`` without the problem's
            ``generator_start`` / ``generator_end``.
        TopologyError
            ``generator_changes: pair`` and a forced change no loop can realise.
        """
        times = np.asarray(problem.times, dtype=float)
        n = times.shape[0] - 1
        if n < 1 or not np.allclose(times, np.arange(n + 1) / n, atol=1e-12):
            raise InputError("splatter 'geodesic': times must be uniform k/n on [0, 1]")
        out = splat(
            mesh,
            problem.sources,
            problem.targets,
            problem.plan,
            n,
            loop_times=self.options.loop_times,
            geodesics=site_geodesics(mesh, self.backends.get("geodesic")),
            spread=self.options.spread,
            sub_edge=self.options.sub_edge,
            pace=self.options.pace,
            generator_indices=_generator_ends(problem),
            generator_changes=self.options.generator_changes,
            N=int(problem.N),
            lanes=self.options.lanes,
        )
        return CurvatureSchedule(
            times=times.copy(),
            vertex_indices=out.vertex_indices,
            boundary_budget=out.boundary_budget,
            paths=out.paths,
            sub_edge=out.sub_edge,
            pace=out.pace,
            plan_paths=out.plan_paths,
        )


def _generator_ends(problem: SplatProblem) -> tuple[np.ndarray, np.ndarray] | None:
    """``(I^0, I^n)`` of the problem, or ``None`` when the runner gave none."""
    g0, g1 = problem.generator_start, problem.generator_end
    if g0 is None or g1 is None:
        return None
    return np.asarray(g0, dtype=np.int64), np.asarray(g1, dtype=np.int64)


def _window(a: Site, b: Site, loop_times: tuple[float, float]) -> tuple[float, float]:
    t1, t2 = loop_times
    la, lb = a[0] == "loop", b[0] == "loop"
    return (t1 if la else 0.0, t2 if lb else 1.0)



def splat(
    mesh: TriMesh,
    sources: Sites,
    targets: Sites,
    plan: np.ndarray,
    n: int,
    *,
    loop_times: tuple[float, float] | None = (0.25, 0.75),
    geodesics: SiteGeodesics | None = None,
    spread: bool | str = False,
    sub_edge: bool = False,
    pace: str = "arc",
    generator_indices: tuple[np.ndarray, np.ndarray] | None = None,
    generator_changes: str = "jump",
    N: int | None = None,
    lanes: bool = False,
) -> CurvatureSchedule:
    """Place the matched indices at every frame (§6.1–6.2).

    Parameters
    ----------
    mesh : TriMesh
    sources, targets : Sites
        The matched sites of the two keyframes.
    plan : ndarray of int64, shape (len(sources), len(targets))
        The integral transport plan (row sums ``sources.index``, column sums
        ``targets.index``).
    n : int
        Number of intervals; frames ``k = 0..n`` at ``t_k = k/n``.
    loop_times : (τ₁, τ₂) or None
        When a loop's index starts to leave / finishes arriving (see module notes).
    geodesics : SiteGeodesics, optional
        Default: shortest edge paths (:func:`~polarinterp.numerics.geodesics.site_geodesics`
        without a backend).
    spread : bool or "auto"
        In the frames ``1..n−1``, move the excess of a vertex holding more than one unit
        of one sign (paths that overlap) to the nearest interior vertices whose closed
        one-ring is free of singularities, one unit each, so that principal matching can
        resolve every singularity. ``"auto"``: only where the stacked index cannot be
        held at all (:func:`stack_infeasible`; elsewhere the detail interpolators'
        legalisation keeps it, and the field stays continuous in time: a spread unit
        jumps to its vertex and back; needs ``N``). Off by default: the paper snaps only.
    sub_edge : bool
        Record the sub-edge flow of the travelling units (``CurvatureSchedule.sub_edge``,
        :mod:`polarinterp.numerics.subedge`; units moved by spreading carry none). Off
        by default (the paper).
    pace : {"arc", "field"}
        The measure along a path in which units move at constant speed and are snapped
        (nearest path vertex): arc length (the paper, default), or the field's rotation
        (:func:`_path_measures`, within its budget of solves).
    generator_indices : ((2g,), (2g,)) int, optional
        The keyframes' generator index numerators ``I^0, I^n`` (needed by
        ``generator_changes="pair"``).
    generator_changes : {"jump", "pair"}
        ``"jump"``: the transfers only (eq. 7 makes any change the keyframes force in one
        frame); ``"pair"``: add the ``±1`` pairs of
        :func:`polarinterp.numerics.handle_pairs.handle_pairs` that make every forced
        generator change continuous (frames ``1..n−1``; their half-loops follow the
        transfers in ``paths``).
    N : int, optional
        Symmetry order (``spread="auto"``, ``lanes``).
    lanes : bool
        A transfer with a loop end whose units no vertex of its path could hold together
        goes in lanes, one path per unit (:func:`_lanes`; needs ``N``). Off by default
        (the paper).

    Returns
    -------
    CurvatureSchedule

    Raises
    ------
    InputError
        Bad ``n``, ``loop_times``, ``spread``, ``pace`` or ``generator_changes``; ``"pair"``
        without ``generator_indices``; ``"auto"`` without ``N``.
    TopologyError
        ``"pair"`` and a forced change no loop can realise.
    """
    if int(n) != n or n < 1:
        raise InputError(f"the number of frame intervals n must be an integer >= 1, got {n!r}")
    lt = (0.0, 1.0) if loop_times is None else (float(loop_times[0]), float(loop_times[1]))
    if not 0.0 <= lt[0] < lt[1] <= 1.0:
        raise InputError(f"loop_times must satisfy 0 <= τ1 < τ2 <= 1, got {loop_times!r}")
    if not any(spread is x for x in (True, False)) and spread != "auto":
        raise InputError(f"spread must be true, false or 'auto', got {spread!r}")
    if spread == "auto" and N is None:
        raise InputError("spread='auto' needs the symmetry order N")
    if lanes and N is None:
        raise InputError("lanes needs the symmetry order N")
    if pace not in ("arc", "field"):
        raise InputError(f"unknown pace {pace!r} (choose field, arc)")
    if generator_changes not in ("jump", "pair"):
        raise InputError(f"unknown generator_changes {generator_changes!r} (choose jump, pair)")
    sg = geodesics or site_geodesics(mesh, None)
    times = np.arange(n + 1) / n
    nV, nB = mesh.n_vertices, mesh.n_boundary_loops
    vertex = np.zeros((n + 1, nV), dtype=np.int64)
    budget = np.zeros((n + 1, nB), dtype=np.int64)
    paths: list[np.ndarray] = []
    flows: list[tuple[int, int, float, int]] = []  # (frame, edge, flow, snapped vertex)
    src, tgt = sources.as_list(), targets.as_list()
    plan = np.asarray(plan, dtype=np.int64)
    moving: list[tuple[Site, Site, int, np.ndarray]] = []
    for i, j in zip(*np.nonzero(plan), strict=True):
        a, b, amount = src[i], tgt[j], int(plan[i, j])
        if a == b and a[0] == "loop":
            budget[:, a[1]] += amount
            paths.append(np.zeros(0, dtype=np.int64))
            continue
        path = np.asarray(sg.path(a, b), dtype=np.int64)
        split = _lanes(mesh, sg, a, b, amount, path, N) if lanes and N is not None else None
        for p, units in split or [(path, amount)]:
            paths.append(p)
            moving.append((a, b, units, p))
    plan_paths = len(paths)
    measures, used = _path_measures(mesh, [m[3] for m in moving], pace, n)
    for (a, b, amount, path), s in zip(moving, measures, strict=True):
        _place(mesh, times, a, b, amount, path, s, lt, vertex, budget, flows)
    if generator_changes == "pair" and mesh.genus > 0 and n >= 2:
        if generator_indices is None:
            raise InputError("generator_changes 'pair' needs the keyframes' generator indices")
        pairs = pair_transfers(mesh, vertex, budget, *generator_indices)
        pair_measures, pair_pace = _path_measures(mesh, [p[3] for p in pairs], used, n)
        used = used if pair_pace == used else "mixed"  # the pairs over the budget
        for (a, b, amount, path), s in zip(pairs, pair_measures, strict=True):
            paths.append(path)
            _place(mesh, times, a, b, amount, path, s, (0.0, 1.0), vertex, budget, flows)
    moved: set[tuple[int, int]] = set()
    if spread:
        previous: list[tuple[int, int]] = []
        orders: dict[int, np.ndarray] = {}  # breadth-first orders, shared by the frames
        for k in range(1, n):
            before = vertex[k].copy()
            previous = _spread_frame(
                mesh, vertex[k], previous, only_infeasible=spread == "auto", N=N,
                orders=orders, held=(vertex[0], vertex[n]),
            )  # fmt: skip
            moved.update((k, int(v)) for v in np.flatnonzero(before != vertex[k]))
    flow = None
    if sub_edge:
        kept = [f for f in flows if (f[0], f[3]) not in moved]  # spread units sit elsewhere
        flow = sp.csr_matrix(
            (
                np.array([f[2] for f in kept], dtype=float),
                (
                    np.array([f[0] for f in kept], dtype=np.int64),
                    np.array([f[1] for f in kept], dtype=np.int64),
                ),
            ),
            shape=(n + 1, mesh.n_edges),
        )
    return CurvatureSchedule(
        times=times,
        vertex_indices=vertex,
        boundary_budget=budget,
        paths=tuple(paths),
        sub_edge=flow,
        pace=used,
        plan_paths=plan_paths,
    )


#: Loop vertices between the ends of neighbouring lanes (:func:`_lanes`): their units'
#: closed one-rings stay apart along parallel paths (a loop too short for every lane at
#: this spacing shares its length evenly).
LANE_SPACING = 4


def _lanes(
    mesh: TriMesh, sg: SiteGeodesics, a: Site, b: Site, amount: int, path: np.ndarray,
    N: int,
) -> list[tuple[np.ndarray, int]] | None:  # fmt: skip
    """One path per unit for a transfer with a loop end that cannot travel as a stack.

    ``None`` (one path) unless ``|amount| > 1``, ``a`` or ``b`` is a loop, and some
    interior vertex of ``path`` could not hold the ``amount`` units together
    (:func:`stack_infeasible`). Else the loop end's vertex on ``path`` is the middle of
    ``L = min(|amount|, loop size)`` loop vertices :data:`LANE_SPACING` apart (a short loop
    shares its length evenly), and lane ``j`` runs from (to) the ``j``-th of them — on
    both loops of a loop → loop transfer, paired in the orientation whose paired ends are
    nearer — carrying ``|amount| / L`` units (the first ``|amount| mod L`` lanes one
    more).

    Returns
    -------
    list of (path, units) or None
        Vertex paths (as :meth:`SiteGeodesics.path`) and signed unit counts summing to
        ``amount``.
    """
    k = abs(int(amount))
    if k < 2 or (a[0] != "loop" and b[0] != "loop"):
        return None
    inner = path[mesh.interior_vertices[path]]
    if inner.size == 0:
        return None
    I = np.zeros(mesh.n_vertices, dtype=np.int64)
    I[inner] = amount
    if not stack_infeasible(mesh, N, I).any():
        return None  # the stack is legal all along: it travels as one singularity

    def ends(site: Site, at: int, count: int) -> np.ndarray | None:
        if site[0] != "loop":
            return None
        cycle = np.asarray(mesh.boundary_loops[site[1]], dtype=np.int64)
        i0 = int(np.flatnonzero(cycle == at)[0])
        step = max(1, min(LANE_SPACING, cycle.size // count))
        offsets = np.floor((np.arange(count) - (count - 1) / 2) * step + 0.5).astype(np.int64)
        return cycle[(i0 + offsets) % cycle.size]

    sizes = [len(mesh.boundary_loops[x[1]]) for x in (a, b) if x[0] == "loop"]
    lanes = min(k, *sizes)
    ea, eb = ends(a, int(path[0]), lanes), ends(b, int(path[-1]), lanes)
    if ea is not None and eb is not None:
        V = mesh.V
        if np.linalg.norm(V[ea] - V[eb[::-1]], axis=1).sum() < np.linalg.norm(
            V[ea] - V[eb], axis=1
        ).sum():
            eb = eb[::-1]
    sign = 1 if amount > 0 else -1
    out = []
    for j in range(lanes):
        start = ("vertex", int(ea[j])) if ea is not None else a
        end = ("vertex", int(eb[j])) if eb is not None else b
        p = path if start == a and end == b else np.asarray(sg.path(start, end), dtype=np.int64)
        out.append((p, sign * (k // lanes + (1 if j < k % lanes else 0))))
    return out


#: In ``pace: field``, no edge counts for less than this share of its path's mean
#: rotation per edge (a unit never jumps an edge whose crossing hardly turns the field).
PACE_FLOOR = 0.05
#: ``pace: field`` solves the face Laplacian once per distinct edge of the segment's
#: paths when they number at most ``max(n + 1, PACE_WORK / |F|)`` (the larger of what the
#: detail offsets cost and ~1 s of solves; rockerarm, 5000 faces: 838), else the segment
#: moves by arc length (measured: chinese_lion's 356 paths have 4559 distinct edges,
#: 42 s of solves).
PACE_WORK = 1 << 22


def _path_measures(
    mesh: TriMesh, paths: list[np.ndarray], pace: str, n: int
) -> tuple[list[np.ndarray], str]:
    """Cumulative measure at each vertex of each path (``[0] = 0``), and the pace used.

    ``field``: each edge weighs :func:`~polarinterp.numerics.subedge.crossing_rotation`
    (all distinct edges solved together), at least :data:`PACE_FLOOR` times its path's
    mean; an edge from a loop to an interior vertex, whose crossing turns the field
    through eq. 6's boundary curvature rather than its ``β_e`` (0 when both its faces
    are in the loop's face group: it was crossed in about a frame), weighs its length
    times the rate of the path's other edges per unit length. A path whose edges turn
    nothing, or that has only edges to loops (or stays on a vertex), keeps arc length.
    Over the budget of :data:`PACE_WORK` every path keeps arc length (``"arc"``).
    Without paths, ``pace`` itself.
    """
    if not paths:  # nothing travels: any pace
        return [], pace
    arcs = [np.linalg.norm(np.diff(mesh.V[p], axis=0), axis=1) for p in paths]
    used = "arc"
    if pace == "field":
        edges = [path_edges(mesh, p) for p in paths]
        flat = np.concatenate(edges)
        distinct = np.unique(flat[flat >= 0])
        if distinct.size <= max(n + 1, PACE_WORK // max(mesh.n_faces, 1)):
            used = "field"
            rot = np.zeros(mesh.n_edges)
            rot[distinct] = crossing_rotation(mesh, distinct)
            vloop = mesh.topology.vertex_loop
            for i, (p, e) in enumerate(zip(paths, edges, strict=True)):
                w = np.where(e >= 0, rot[np.maximum(e, 0)], 0.0)
                # an edge to a loop turns the field through eq. 6's boundary curvature, not
                # its β_e (0 when both its faces are in the loop's face group): it goes at
                # the rate of the path's other edges per unit length
                to_loop = (vloop[p[:-1]] >= 0) != (vloop[p[1:]] >= 0)
                if to_loop.any():
                    rest, arc = ~to_loop, arcs[i]
                    if not (w[rest].sum() > 0.0 and arc[rest].sum() > 0.0):
                        continue  # nothing else to go by: arc length
                    w[to_loop] = arc[to_loop] * (w[rest].sum() / arc[rest].sum())
                if w.size and w.mean() > 0.0:
                    arcs[i] = np.maximum(w, PACE_FLOOR * w.mean())
    return [np.concatenate([[0.0], np.cumsum(seg)]) for seg in arcs], used


def _place(
    mesh: TriMesh,
    times: np.ndarray,
    a: Site,
    b: Site,
    amount: int,
    path: np.ndarray,
    s: np.ndarray,
    lt: tuple[float, float],
    vertex: np.ndarray,
    budget: np.ndarray,
    flows: list[tuple[int, int, float, int]],
) -> None:
    """Add one transfer's index to every frame (in place), recording its sub-edge flow.

    ``s`` is the cumulative measure at the path's vertices in which the unit moves at
    constant speed (:func:`_path_measures`). All frames at once: frame 0 and ``n`` at the
    transfer's ends, a loop end's waiting frames in its budget, the travelling frames at
    their snapped path vertex (:func:`~polarinterp.numerics.subedge.sub_edge_positions`);
    ``flows`` gets ``(frame, edge, amount · flow, snapped vertex)`` in frame order.
    """
    n = times.size - 1
    vloop = mesh.topology.vertex_loop
    length = float(s[-1])
    ta, tb = _window(a, b, lt)
    a_loop, b_loop = a[0] == "loop", b[0] == "loop"
    site = np.full(n + 1, -1, dtype=np.int64)  # the frame's vertex, or -1 in a loop site
    loop = np.full(n + 1, -1, dtype=np.int64)  # the loop site's loop, where site is -1
    if a_loop:
        loop[0] = a[1]
    else:
        site[0] = path[0]
    if b_loop:
        loop[n] = b[1]
    else:
        site[n] = path[-1]
    ks = np.arange(1, n)
    t = times[1:n]
    wait_a = (t < ta) & a_loop
    wait_b = ~wait_a & (t > tb) & b_loop
    loop[ks[wait_a]] = a[1]
    loop[ks[wait_b]] = b[1]
    travel = ~(wait_a | wait_b)
    if travel.any():
        kt = ks[travel]
        u = np.minimum(np.maximum((t[travel] - ta) / (tb - ta), 0.0), 1.0)
        where, edge, f = sub_edge_positions(mesh, path, s, u * length)
        site[kt] = where
        rec = edge >= 0  # snapped to a loop's vertex too: the unit is entering or leaving
        flows.extend(
            zip(kt[rec].tolist(), edge[rec].tolist(), (amount * f[rec]).tolist(),
                where[rec].tolist(), strict=True)
        )  # fmt: skip
    at_vertex = site >= 0
    on_loop = np.where(at_vertex, vloop[np.maximum(site, 0)], loop)  # a boundary vertex's loop
    kb = np.flatnonzero(on_loop >= 0)
    budget[kb, on_loop[kb]] += amount  # one entry per frame: no repeated (k, loop) pairs
    kv = np.flatnonzero(at_vertex & (on_loop < 0))
    vertex[kv, site[kv]] += amount


def stack_infeasible(
    mesh: TriMesh, N: int, I: np.ndarray, held: tuple[np.ndarray, ...] = ()
) -> np.ndarray:
    r"""Vertices whose index no legal connection can hold.

    Principal matching sees index :math:`I_v` at ``v`` only if the circulation
    :math:`2π I_v/N - \bar K_v` is a sum of one rotation per interior edge at ``v``,
    each below :math:`π/N`: a necessary condition is
    :math:`|2π I_v/N - \bar K_v| < (1 - \text{margin})\, \deg_{int}(v)\, π/N`
    (``margin`` = :data:`STACK_MARGIN`), the rotations the legalisation allows
    everywhere. It also allows every edge the rotation a keyframe has there, so a
    circulation at ``v`` no larger than one a keyframe holds at ``v``, among the same
    indices on ``v``'s closed two-ring as in that keyframe, is not infeasible: a keyframe
    designed with a stack the margin alone would refuse (``+3/6`` at a vertex of degree
    6, every edge at 0.98 π/N) keeps it while nothing else comes near (with other units
    beside it, the patch QPs of the legalisation may find no legal field: it is spread).

    Parameters
    ----------
    mesh : TriMesh
    N : int
    I : (|V|,) int
        Index numerators of one frame.
    held : tuple of (|V|,) int
        The keyframes' index numerators (frames 0 and n of the schedule).

    Returns
    -------
    (|V|,) bool
        ``True`` at interior vertices with ``|I_v| > 1`` that fail the condition.
    """
    deg = mesh.cached(
        "splatter.interior_degree",
        lambda: np.bincount(
            mesh.topology.edges[mesh.interior_edges].ravel(), minlength=mesh.n_vertices
        ),
    )
    K = mesh.angle_defect
    circ = np.abs(TWO_PI * np.asarray(I, dtype=float) / N - K)
    bound = (1.0 - STACK_MARGIN) * deg * np.pi / N
    out = (np.abs(I) > 1) & mesh.interior_vertices & (circ >= bound)
    if not held or not out.any():
        return out
    from polarinterp.numerics.patch_qp import grow

    I = np.asarray(I)
    held = tuple(np.asarray(H) for H in held)
    for v in np.flatnonzero(out):
        ring2 = grow(mesh.vertex_adjacency, np.array([v]), 2)  # the closed two-ring
        for H in held:
            if abs(TWO_PI * H[v] / N - K[v]) >= circ[v] and np.array_equal(I[ring2], H[ring2]):
                out[v] = False  # as the keyframe holds it, in the same neighbourhood
                break
    return out


def _spread_frame(
    mesh: TriMesh,
    I: np.ndarray,
    previous: list[tuple[int, int]] | None = None,
    *,
    only_infeasible: bool = False,
    N: int | None = None,
    orders: dict[int, np.ndarray] | None = None,
    held: tuple[np.ndarray, ...] = (),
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
    orders : dict, optional
        Breadth-first vertex orders from crowded vertices, filled (up to
        :data:`SPREAD_ORDER_BYTES`) and reused: the splatter shares one across its
        frames (a stack stays on its vertex for several frames, and each order is a
        search of the whole mesh).
    held : tuple of (|V|,) int
        The keyframes' index numerators (``only_infeasible``, see :func:`stack_infeasible`).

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
        crowded = np.flatnonzero(stack_infeasible(mesh, N, I, held))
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
        order = None if orders is None else orders.get(int(v))
        if order is None:
            order = breadth_first_order(A, int(v), directed=False, return_predecessors=False)
            if orders is not None and (len(orders) + 1) * order.nbytes <= SPREAD_ORDER_BYTES:
                orders[int(v)] = order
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
