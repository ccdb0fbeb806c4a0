r"""Which indices a mesh can carry: the cut conditions of a legal connection.

A field shows principal matching the indices of its connection :math:`θ` only if
:math:`|θ_e| < π/N` on every interior edge (*legal*). A legal connection with
prescribed holonomies is a flow on the edge graph — each boundary loop contracted to one
node — with demand :math:`c_v = 2πI_v/N − \bar K_v` at an interior vertex,
:math:`c_b = 2πI_b/N − \bar K_b` at a loop, and capacity π/N on every interior edge in
each direction. By Hoffman's circulation theorem it exists iff every node set :math:`S`
satisfies

.. math::  \Bigl|\sum_{s∈S} c_s\Bigr| < \frac{π}{N}\,|δS|

(the number of interior edges leaving :math:`S`); generator holonomies add constraints
the cut test does not see.

:func:`check_realisable` tests, before any solve and each with its own message, the
realistic obstructions: one vertex (an index too large for its valence, or a sharp cone
that cannot be regular: :func:`admissible_indices`, :func:`forced_indices`), one
boundary loop, two adjacent vertices, and a cluster of adjacent prescribed
singularities. Two singularities on adjacent vertices are *not* an obstruction by
themselves (two +1/4 on adjacent valence-6 vertices need π across ten edges that carry
2.5π); only their sum against the edges around them is. :func:`diagnose` finds any other
violated set by a maximum-flow minimum cut.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import UnrealisableError
from polarinterp.mesh import TriMesh

TWO_PI = 2 * np.pi


def _degrees(mesh: TriMesh) -> np.ndarray:
    """Interior edges at each vertex ``(|V|,)``."""
    t = mesh.topology
    return np.bincount(t.edges[t.interior].reshape(-1), minlength=mesh.n_vertices)


def admissible_indices(mesh: TriMesh, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest index numerator each interior vertex can hold on its own.

    ``I`` is admissible at ``v`` iff ``|2πI/N − K̄_v| < deg(v) π/N``: the field turns by
    ``2πI/N − K̄_v`` around ``v`` and principal matching sees less than ``π/N`` per edge.

    Returns
    -------
    lo, hi : (|V|,) int64
        Inclusive bounds (``0, 0`` at boundary vertices). A vertex with ``lo > 0`` or
        ``hi < 0`` (a sharp cone of a coarse mesh) cannot be regular at this ``N``.
    """
    x = N * mesh.angle_defect / TWO_PI
    half = _degrees(mesh) / 2.0
    lo = np.floor(x - half).astype(np.int64) + 1
    hi = np.ceil(x + half).astype(np.int64) - 1
    inner = mesh.interior_vertices
    return np.where(inner, lo, 0), np.where(inner, hi, 0)


def forced_indices(mesh: TriMesh, N: int) -> dict[int, int]:
    """``{vertex: I}`` for the interior vertices that cannot have index 0 at this ``N``.

    ``I`` is the admissible numerator nearest to 0 (see :func:`admissible_indices`).
    """
    lo, hi = admissible_indices(mesh, N)
    v = np.flatnonzero((lo > 0) | (hi < 0))
    return {int(u): int(lo[u] if lo[u] > 0 else hi[u]) for u in v}


def _fmt_index(i: int, N: int) -> str:
    return f"{i:+d}/{N}"


def _cut_message(
    what: str, need: float, n_edges: int, lim: float, hint: str, it: str = "it"
) -> str:
    return (
        f"{what}: the indices cannot be realised on this mesh (it is too coarse there): "
        f"the field must turn by {abs(need):.3f} rad around {it}, but principal matching "
        f"sees at most π/N = {lim:.3f} rad across each of the {n_edges} edges around {it} "
        f"({n_edges * lim:.3f} rad in all); {hint}"
    )


def check_realisable(mesh: TriMesh, N: int, Iv: np.ndarray, Ib: np.ndarray | None) -> None:
    """Raise :class:`UnrealisableError` for the obstructions of the module notes.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    Iv : (|V|,) int
        Index numerators at interior vertices (0 at boundary vertices).
    Ib : (|B|,) int or None
        Index numerators of the boundary loops; ``None`` (not chosen yet, as in
        ``polarinterp validate``) skips the loops' test, the others need only ``Iv``.
    """
    lim = np.pi / N
    tight = 1.0 - 1e-9
    t = mesh.topology
    inner = mesh.interior_vertices
    deg = _degrees(mesh)
    Kbar = mesh.angle_defect
    c = np.where(inner, TWO_PI * Iv / N - Kbar, 0.0)
    # one vertex
    bad = np.flatnonzero(inner & (np.abs(c) >= tight * lim * deg))
    if bad.size:
        v = int(bad[np.argmax(np.abs(c[bad]) / np.maximum(deg[bad], 1))])
        lo, hi = admissible_indices(mesh, N)
        rng = f"{_fmt_index(int(lo[v]), N)} … {_fmt_index(int(hi[v]), N)}"
        if Iv[v] == 0:
            hint = (
                f"the vertex is a cone of angle defect {Kbar[v]:.3f} rad with {deg[v]} edges and "
                f"cannot be regular at N={N}: prescribe an index in {rng} there, or subdivide "
                "the mesh around it"
            )
        else:
            hint = f"indices in {rng} fit there; lower the index or subdivide the mesh around it"
        raise UnrealisableError(
            _cut_message(
                f"vertex {v} (index {_fmt_index(int(Iv[v]), N)}, {deg[v]} edges)",
                c[v], int(deg[v]), lim, hint,
            ),
            vertices=(v,),
        )
    # one boundary loop (contracted to one node: chords inside it do not count)
    node = np.where(inner, np.arange(mesh.n_vertices), mesh.n_vertices + t.vertex_loop)
    ie = t.edges[t.interior]
    na, nb_ = node[ie[:, 0]], node[ie[:, 1]]
    for b, lp in enumerate(mesh.boundary_loops if Ib is not None else ()):
        me = mesh.n_vertices + b
        k = int(np.count_nonzero((na == me) != (nb_ == me)))
        cb = TWO_PI * int(Ib[b]) / N - float(mesh.loop_defect[b])
        if abs(cb) >= tight * lim * k:
            raise UnrealisableError(
                _cut_message(
                    f"boundary loop {b} (index {_fmt_index(int(Ib[b]), N)}, {len(lp)} vertices)",
                    cb, k, lim, "give the loop another index or subdivide the mesh near it",
                ),
                vertices=tuple(int(v) for v in lp[:1]),
            )
    # two adjacent interior vertices
    both = inner[ie[:, 0]] & inner[ie[:, 1]]
    pair = ie[both]
    need = c[pair[:, 0]] + c[pair[:, 1]]
    k = deg[pair[:, 0]] + deg[pair[:, 1]] - 2
    over = np.flatnonzero(np.abs(need) >= tight * lim * k)
    if over.size:
        j = int(over[np.argmax(np.abs(need[over]) / k[over])])
        u, v = (int(x) for x in pair[j])
        raise UnrealisableError(
            _cut_message(
                f"adjacent vertices {u} and {v} (indices {_fmt_index(int(Iv[u]), N)} and "
                f"{_fmt_index(int(Iv[v]), N)})",
                need[j], int(k[j]), lim,
                "move one singularity away from the other, or subdivide the mesh there",
                "them",
            ),
            vertices=(u, v),
        )
    # clusters of adjacent prescribed singularities
    sing = inner & (Iv != 0)
    if np.count_nonzero(sing) >= 3:
        from scipy.sparse.csgraph import connected_components

        A = mesh.vertex_adjacency
        S = np.flatnonzero(sing)
        n_comp, lab = connected_components(A[S][:, S], directed=False)
        sizes = np.bincount(lab, minlength=n_comp)
        for comp in np.flatnonzero(sizes >= 3):
            members = S[lab == comp]
            _check_set(mesh, N, members, c, node, ie, lim, tight, Iv)


def _check_set(
    mesh: TriMesh,
    N: int,
    members: np.ndarray,
    c: np.ndarray,
    node: np.ndarray,
    ie: np.ndarray,
    lim: float,
    tight: float,
    Iv: np.ndarray,
    hint: str = "spread the singularities apart, or subdivide the mesh there",
) -> None:
    inS = np.zeros(node.max() + 1, dtype=bool)
    inS[node[members]] = True
    k = int(np.count_nonzero(inS[node[ie[:, 0]]] != inS[node[ie[:, 1]]]))
    need = float(c[members].sum())
    if abs(need) >= tight * lim * k:
        sings = [f"{int(v)}: {_fmt_index(int(Iv[v]), N)}" for v in members if Iv[v]][:8]
        raise UnrealisableError(
            _cut_message(
                f"the {members.size} vertices around vertex {int(members[0])} "
                f"(singularities {', '.join(sings) or 'none'})",
                need, k, lim, hint, "them",
            ),
            vertices=tuple(int(v) for v in members),
        )


def diagnose(mesh: TriMesh, N: int, Iv: np.ndarray, Ib: np.ndarray, bound: float) -> None:
    """Name the vertex set that blocks a legal field (raise), when the cut test finds one.

    A maximum flow on the edge graph (integer capacities: ``bound`` is 2¹⁶ units per
    edge) with the demands of the module notes; the source side of a minimum cut whose
    real-valued demand exceeds ``bound · |δS|`` is reported (the smaller side). Returns
    normally when no cut is violated.
    """
    from scipy.sparse.csgraph import breadth_first_order, maximum_flow

    t = mesh.topology
    nV, nB = mesh.n_vertices, mesh.n_boundary_loops
    inner = mesh.interior_vertices
    node = np.where(inner, np.arange(nV), nV + t.vertex_loop)
    c = np.zeros(nV + nB)
    c[:nV] = np.where(inner, TWO_PI * Iv / N - mesh.angle_defect, 0.0)
    c[nV:] = TWO_PI * np.asarray(Ib) / N - mesh.loop_defect
    ie = t.edges[t.interior]
    a, b = node[ie[:, 0]], node[ie[:, 1]]
    keep = a != b
    a, b = a[keep], b[keep]
    unit = 2.0**16 / bound
    cap = 2**16
    src, snk = nV + nB, nV + nB + 1
    supply = np.rint(c * unit).astype(np.int64)
    pos, neg = np.flatnonzero(supply > 0), np.flatnonzero(supply < 0)
    rows = np.concatenate([a, b, np.full(pos.size, src), neg])
    cols = np.concatenate([b, a, pos, np.full(neg.size, snk)])
    vals = np.concatenate(
        [np.full(2 * a.size, cap), supply[pos], -supply[neg]]
    )
    if vals.size and vals.max() >= 2**31:
        return  # demands beyond int32: the single-vertex test has already failed
    C = sp.csr_matrix((vals.astype(np.int32), (rows, cols)), shape=(snk + 1, snk + 1))
    C.sum_duplicates()
    res = maximum_flow(C, src, snk, method="dinic")
    R = (C - res.flow).tocsr()
    R.data = np.where(R.data > 0, 1, 0).astype(np.int32)
    R.eliminate_zeros()
    reach = breadth_first_order(R, src, directed=True, return_predecessors=False)
    inS = np.zeros(snk + 1, dtype=bool)
    inS[reach] = True
    inS[[src, snk]] = False
    k = int(np.count_nonzero(inS[a] != inS[b]))
    need = float(c[inS[: nV + nB]].sum())
    if k == 0 or abs(need) < bound * k:
        return
    side = inS[: nV + nB]
    if np.count_nonzero(side) > (nV + nB) / 2:
        side = ~side & np.concatenate([inner, np.ones(nB, dtype=bool)])
    verts = np.flatnonzero(side[:nV])
    loops = np.flatnonzero(side[nV:])
    hub = int(verts[np.argmax(np.abs(c[verts]))]) if verts.size else -1
    sings = [f"{int(v)}: {_fmt_index(int(Iv[v]), N)}" for v in verts if Iv[v]][:8]
    what = f"the {verts.size} vertices around vertex {hub}" if verts.size else "the loops"
    if loops.size:
        what += f" with boundary loop(s) {', '.join(str(int(x)) for x in loops)}"
    what += f" (singularities {', '.join(sings) or 'none'})"
    lim = np.pi / N
    raise UnrealisableError(
        f"{what}: the indices cannot be realised on this mesh (it is too coarse there): the "
        f"field must turn by {abs(need):.3f} rad around them, but the {k} edges around them "
        f"carry at most {k * lim:.3f} rad (π/N each)"
        + ("" if abs(need) >= k * lim else f", and {k * bound:.3f} rad with a safety margin")
        + "; spread the singularities or subdivide the mesh there",
        vertices=tuple(int(v) for v in verts[:1000]),
    )
