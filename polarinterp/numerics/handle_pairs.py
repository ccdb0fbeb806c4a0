r"""Forced generator changes made continuous: a pair travels once around a handle.

When the keyframes' generator indices differ by more than the singularities' crossings
explain (:math:`F = I^n - I^0 - C^n \ne 0`, :mod:`polarinterp.numerics.crossings`), no
continuous family of fields with those singularity paths joins them: eq. 7 has to change
:math:`I_c - C_c` somewhere, and the whole field turns in that frame. The change can be
made continuous by adding singularities that cross the cycles the right number of times
and vanish again: for every unit of :math:`F_c` a :math:`\pm 1` pair is created at a
vertex ``a`` of a closed loop :math:`γ_c` that crosses cycle ``c`` once (with the sign
of :math:`F_c`) and no other generator cycle; the ``+1`` travels forward along
:math:`γ_c` and the ``−1`` backward, both at constant speed over the whole interval,
and they annihilate at the loop's far point ``b`` at ``t = 1``. Their crossings add
:math:`G γ_c = \operatorname{sign}(F_c) e_c` per pair, so :math:`I - C` stays constant.

:func:`conjugate_loop` finds a short such loop: one crossing edge of ``c`` plus a
shortest path (Dijkstra on edge lengths) through edges no generator cycle crosses,
trying a few crossing edges spread along the cycle; interior vertices are preferred
(a loop through a boundary loop would hand the pair's index to eq. 6).
:func:`pair_transfers` gives the pairs as transfers the splatter places like the
matching's (``generator_changes: pair``, ``plugins/splatter.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import TopologyError
from polarinterp.mesh import TriMesh

__all__ = ["HandlePair", "conjugate_loop", "handle_pairs", "pair_transfers"]

#: Crossing edges of a cycle tried as the loop's crossing (spread along the cycle).
CANDIDATES = 12


@dataclass(frozen=True)
class HandlePair:
    """One ``±1`` pair realising a unit of forced change on one generator cycle.

    Attributes
    ----------
    cycle : int
    amount : int
        ``±1``: the change of ``I_c`` the pair's crossings make.
    forward, backward : (m,) int64
        Vertex paths from the creation vertex ``a`` to the annihilation vertex ``b``:
        the ``+1`` travels ``forward``, the ``−1`` travels ``backward`` (the rest of the
        loop, reversed).
    length : float
        Length of the whole loop.
    """

    cycle: int
    amount: int
    forward: np.ndarray
    backward: np.ndarray
    length: float


def _allowed_graph(
    mesh: TriMesh, interior_only: bool, blocked: np.ndarray | None = None
) -> sp.csr_matrix:
    """Edge lengths of the edges no generator cycle crosses (symmetric CSR).

    ``blocked`` (``(|V|,)`` bool) removes every edge touching those vertices.
    """
    E = mesh.topology.edges
    crossed = np.asarray(abs(mesh.generators).sum(axis=0)).ravel() > 0
    keep = ~crossed
    if interior_only:
        inner = mesh.topology.vertex_loop < 0
        keep &= inner[E[:, 0]] & inner[E[:, 1]]
    if blocked is not None:
        keep &= ~blocked[E[:, 0]] & ~blocked[E[:, 1]]
    e = np.flatnonzero(keep)
    w = np.linalg.norm(mesh.V[E[e, 0]] - mesh.V[E[e, 1]], axis=1)
    w = np.maximum(w, 1e-12 * max(float(w.max(initial=0.0)), 1.0))
    nV = mesh.n_vertices
    return sp.csr_matrix(
        (np.concatenate([w, w]), (np.concatenate([E[e, 0], E[e, 1]]),
                                  np.concatenate([E[e, 1], E[e, 0]]))),
        shape=(nV, nV),
    )


def conjugate_loop(
    mesh: TriMesh, cycle: int, sign: int, blocked: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """A short closed vertex loop crossing generator ``cycle`` once, no other cycle.

    Parameters
    ----------
    mesh : TriMesh
    cycle : int
        Row of ``mesh.generators``.
    sign : {1, -1}
        The crossing's contribution ``G_c · γ`` (an index ``+1`` travelling along the
        loop changes ``I_c`` by ``sign``).
    blocked : (|V|,) bool, optional
        Vertices the loop must avoid.

    Returns
    -------
    loop : (m+1,) int64
        Vertices, ``loop[0] == loop[-1]``.
    length : float

    Raises
    ------
    TopologyError
        No such loop exists (a generator cycle that every path must cross again).
    """
    from scipy.sparse.csgraph import dijkstra

    G = mesh.generators.tocsc()
    E = mesh.topology.edges
    col = G[cycle].toarray().ravel()
    others = np.asarray(abs(G).sum(axis=0)).ravel() - np.abs(col)
    cand = np.flatnonzero((col != 0) & (others == 0))
    for interior_only in (True, False):
        W = _allowed_graph(mesh, interior_only, blocked)
        ok = cand
        if interior_only:
            inner = mesh.topology.vertex_loop < 0
            ok = cand[inner[E[cand, 0]] & inner[E[cand, 1]]]
        if blocked is not None:
            ok = ok[~blocked[E[ok, 0]] & ~blocked[E[ok, 1]]]
        if ok.size == 0:
            continue
        pick = ok[np.linspace(0, ok.size - 1, min(CANDIDATES, ok.size)).astype(int)]
        best: tuple[float, np.ndarray] | None = None
        for e in pick:
            a, b = int(E[e, 0]), int(E[e, 1])
            # an index moving a -> b along e (canonical direction) adds G[c, e]
            p, q = (a, b) if col[e] * sign > 0 else (b, a)
            dist, pred = dijkstra(W, indices=q, return_predecessors=True)
            if not np.isfinite(dist[p]):
                continue
            length = float(dist[p]) + float(np.linalg.norm(mesh.V[a] - mesh.V[b]))
            if best is None or length < best[0]:
                back = [p]
                while back[-1] != q:
                    back.append(int(pred[back[-1]]))
                best = (length, np.array([p, *back[::-1]], dtype=np.int64))
        if best is not None:
            return best[1], best[0]
    raise TopologyError(
        f"no loop crosses generator cycle {cycle} once and no other cycle "
        "(cannot realise its forced change continuously)"
    )


def _split(mesh: TriMesh, loop: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Halves of a closed loop from ``loop[0]`` to the vertex half-way round (by length)."""
    seg = np.linalg.norm(np.diff(mesh.V[loop], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    mid = int(np.clip(np.argmin(np.abs(s - 0.5 * s[-1])), 1, loop.size - 2))
    return loop[: mid + 1].copy(), loop[mid:][::-1].copy(), mid


#: Clearances (in edges) tried, largest first, between a pair's loop and other index.
CLEARANCES = (3, 2, 1, 0)
#: A loop with clearance may be this much longer than the shortest one.
MAX_DETOUR = 2.0


def handle_pairs(
    mesh: TriMesh, forced: np.ndarray, occupied: np.ndarray | None = None
) -> list[HandlePair]:
    """The pairs that realise a forced change ``F`` continuously (one per unit).

    Parameters
    ----------
    mesh : TriMesh
    forced : (2g,) int
        ``F = I^n − I^0 − C^n``.
    occupied : (|V|,) bool, optional
        Vertices that hold index in some frame. Each loop keeps the largest clearance
        of :data:`CLEARANCES` (edges) from them and from the loops already chosen for
        which it is at most :data:`MAX_DETOUR` times the shortest loop, so that the
        pairs do not crowd other singularities (which the legalisation would then have
        to separate).

    Returns
    -------
    list of HandlePair
        ``|F_c|`` pairs for every cycle ``c``; a cycle's pairs share its loop and start
        at vertices spread evenly along it.

    Raises
    ------
    TopologyError
        From :func:`conjugate_loop`.
    """
    out: list[HandlePair] = []
    F = np.asarray(forced, dtype=np.int64).ravel()
    taken = np.zeros(mesh.n_vertices, dtype=bool) if occupied is None else occupied.copy()
    for c in np.flatnonzero(F):
        sign = 1 if F[c] > 0 else -1
        loop, length = _clear_loop(mesh, int(c), sign, taken)
        taken[loop] = True
        ring = loop[:-1]
        count = int(abs(F[c]))
        for i in range(count):
            shift = (i * ring.size) // count
            rolled = np.concatenate([np.roll(ring, -shift), np.roll(ring, -shift)[:1]])
            fwd, bwd, _ = _split(mesh, rolled)
            out.append(HandlePair(int(c), sign, fwd, bwd, length))
    return out


def _clear_loop(
    mesh: TriMesh, cycle: int, sign: int, taken: np.ndarray
) -> tuple[np.ndarray, float]:
    """:func:`conjugate_loop` keeping the largest clearance from ``taken`` it can."""
    loop, length = conjugate_loop(mesh, cycle, sign)
    if not taken.any():
        return loop, length
    A = mesh.vertex_adjacency
    near = taken.copy()
    rings = [near.copy()]
    for _ in range(max(CLEARANCES)):
        near = near | (A @ near.astype(float) > 0)
        rings.append(near.copy())
    for r in CLEARANCES:
        if r == 0:
            break
        try:
            cand, clen = conjugate_loop(mesh, cycle, sign, blocked=rings[r])
        except TopologyError:
            continue
        if clen <= MAX_DETOUR * length:
            return cand, clen
    return loop, length


def pair_transfers(
    mesh: TriMesh,
    vertex: np.ndarray,
    budget: np.ndarray,
    indices_start: np.ndarray,
    indices_end: np.ndarray,
) -> list[tuple[tuple[str, int], tuple[str, int], int, np.ndarray]]:
    """The ``±1`` half-loop transfers that make the forced generator changes continuous.

    Parameters
    ----------
    mesh : TriMesh
    vertex : (n+1, |V|) int
        Interior-vertex index numerators per frame of the matched transfers.
    budget : (n+1, |B|) int
        Loop budgets per frame.
    indices_start, indices_end : (2g,) int
        The keyframes' generator index numerators ``I^0``, ``I^n``.

    Returns
    -------
    list of (source, target, amount, path)
        Two per pair of :func:`handle_pairs` for ``F = I^n − I^0 − C^n``
        (:func:`~polarinterp.numerics.crossings.generator_crossings` of the frames): the
        ``+1`` along ``forward`` and the ``−1`` along ``backward``, both from vertex
        ``a`` to vertex ``b`` (sites ``("vertex", v)``), travelling over ``[0, 1]``.
    """
    from polarinterp.numerics.crossings import generator_crossings

    I0 = np.asarray(indices_start, dtype=np.int64).ravel()
    I1 = np.asarray(indices_end, dtype=np.int64).ravel()
    C = generator_crossings(mesh, vertex, budget)
    occupied = np.any(np.asarray(vertex) != 0, axis=0)
    out: list[tuple[tuple[str, int], tuple[str, int], int, np.ndarray]] = []
    for pair in handle_pairs(mesh, I1 - I0 - C[-1], occupied):
        a, b = ("vertex", int(pair.forward[0])), ("vertex", int(pair.forward[-1]))
        out.append((a, b, 1, pair.forward))
        out.append((a, b, -1, pair.backward))
    return out
