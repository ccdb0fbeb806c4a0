"""Spanning trees of the primal and dual graphs, and homology generators.

Tree–cotree (Eppstein 2003) with boundary: every boundary loop is contracted to a
single node, a primal BFS tree is grown over the contracted vertex graph (interior
edges only), a dual BFS tree is grown over the faces through the remaining interior
edges, and each of the ``2g`` edges left over closes one dual generator cycle. With
the loops contracted the leftover count is ``|E_i| − (|F|−1) − (|V|−|V_B|+|B|−1) = 2g``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from polarinterp.errors import InputError
from polarinterp.mesh.topology import Topology


@dataclass(frozen=True, eq=False)
class DualTree:
    """A BFS spanning tree of the dual graph (faces joined through interior edges).

    Attributes
    ----------
    root : int
        Root face.
    order : (|F|,) int64
        Faces in BFS order (``order[0] == root``).
    parent : (|F|,) int64
        Parent face, ``-1`` at the root.
    parent_edge : (|F|,) int64
        Edge shared with the parent, ``-1`` at the root.
    sign : (|F|,) float
        ``+1`` when the parent is ``L(e)`` (the tree edge is crossed ``L → R``), else ``−1``.
    levels : tuple of (k,) int64 arrays
        Faces grouped by depth, for vectorised integration root → leaves.
    """

    root: int
    order: np.ndarray
    parent: np.ndarray
    parent_edge: np.ndarray
    sign: np.ndarray
    levels: tuple[np.ndarray, ...]

    @cached_property
    def _by_level(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The non-root faces level by level (built on first use).

        Returns ``(child, parent, edge, sign, bounds)``: the faces of ``levels[1:]``
        concatenated, their parents, parent edges and signs; level ``j`` holds the entries
        ``bounds[j] − 1 .. bounds[j+1] − 2``.
        """
        child = np.concatenate(self.levels)[1:]
        bounds = np.cumsum([0] + [lev.size for lev in self.levels])
        return (child, self.parent[child], self.parent_edge[child], self.sign[child],
                bounds)  # fmt: skip

    def integrate(
        self,
        omega: np.ndarray,
        value_at_root: np.ndarray | float,
        shift: np.ndarray | None = None,
    ) -> np.ndarray:
        """Integrate a dual 1-form along the tree.

        Solves ``x[child] = x[parent] + sign · (omega + shift)[parent_edge]`` from the
        root, one level at a time. The increments ``sign · (omega + shift)`` of every
        face are gathered once, in level order (:attr:`_by_level`), so a level costs one
        gather of its parents' values and one add (C-ordered ``np.take``: a gather
        ``x[:, idx]`` would be laid out face-major). The same operations on the same
        numbers as a loop over faces in BFS order.

        Parameters
        ----------
        omega : (|E|,) or (k, |E|) float
            Dual 1-form(s) oriented ``L → R``.
        value_at_root : float or (k,)
            Value(s) at the root face.
        shift : (|E|,) float, optional
            A 1-form added to every row of ``omega`` (the transport ``ρ``), without an
            ``(k, |E|)`` sum being formed.

        Returns
        -------
        (|F|,) or (k, |F|) float
        """
        omega = np.asarray(omega, dtype=float)
        single = omega.ndim == 1
        om = omega[None, :] if single else omega
        child, parent, edge, sign, bounds = self._by_level
        step = np.take(om, edge, axis=1)  # (k, |F| − 1): each non-root face's increment
        if shift is not None:
            step += np.asarray(shift, dtype=float)[edge]
        step *= sign
        x = np.empty((om.shape[0], self.order.shape[0]))
        x[:, self.root] = value_at_root
        for j in range(1, bounds.shape[0] - 1):
            lev = slice(int(bounds[j]) - 1, int(bounds[j + 1]) - 1)
            v = np.take(x, parent[lev], axis=1)
            v += step[:, lev]
            x[:, child[lev]] = v
        return x[0] if single else x


def _unique_pairs(a: np.ndarray, b: np.ndarray, ids: np.ndarray, n: int):
    """Drop self-loops and parallel edges; keep one edge id per unordered node pair."""
    keep = a != b
    a, b, ids = a[keep], b[keep], ids[keep]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * np.int64(n) + hi
    _, first = np.unique(key, return_index=True)
    return lo[first], hi[first], ids[first]


def _bfs_tree(n: int, a: np.ndarray, b: np.ndarray, ids: np.ndarray, root: int):
    """BFS tree over an undirected simple graph; returns (order, pred, pred_edge_id)."""
    lo, hi, eid = _unique_pairs(a, b, ids, n)
    m = lo.shape[0]
    rows = np.concatenate([lo, hi])
    cols = np.concatenate([hi, lo])
    data = np.concatenate([np.arange(m), np.arange(m)]) + 1  # 1-based so 0 is not dropped
    G = sp.csr_matrix((data.astype(np.float64), (rows, cols)), shape=(n, n))
    order, pred = breadth_first_order(G, root, directed=False, return_predecessors=True)
    pred_edge = np.full(n, -1, dtype=np.int64)
    child = order[1:]
    if child.size == 0:  # a single node (one face, or one contracted vertex): no tree edge
        return order, pred.astype(np.int64), pred_edge
    # look up the edge joining child and its predecessor
    hit = G[pred[child], child]
    val = (hit.toarray() if sp.issparse(hit) else np.asarray(hit)).ravel().astype(np.int64) - 1
    pred_edge[child] = eid[val]
    return order, pred.astype(np.int64), pred_edge


def _bfs_depth(order: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Depth ``(n,)`` int64 of every node of a BFS tree given its BFS ``order`` and ``pred``.

    In BFS order a level's children follow it as one run whose parents lie in that level
    (the queue is first-in first-out), so the levels' bounds come from one
    ``searchsorted`` each on the parents' places. Checked against
    ``depth[child] = depth[parent] + 1``; a tree whose order is not level by level goes
    node by node.
    """
    n = order.shape[0]
    depth = np.zeros(pred.shape[0], dtype=np.int64)
    if n <= 1:
        return depth
    place = np.empty(pred.shape[0], dtype=np.int64)
    place[order] = np.arange(n)
    up = place[pred[order[1:]]]  # parent's place of the nodes at places 1 .. n−1
    if np.all(up[1:] >= up[:-1]):
        bounds = [0, 1]
        while bounds[-1] < n:  # level j+1: the nodes whose parents are in level j
            nxt = 1 + int(np.searchsorted(up, bounds[-1], side="left"))
            if nxt <= bounds[-1]:  # a parent after its child: not a BFS order
                break
            bounds.append(nxt)
        if bounds[-1] == n:
            sizes = np.diff(bounds)
            depth[order] = np.repeat(np.arange(sizes.shape[0]), sizes)
            child = order[1:]
            if np.array_equal(depth[child], depth[pred[child]] + 1):
                return depth
            depth[:] = 0
    for f in order[1:]:  # parents come first
        depth[f] = depth[pred[f]] + 1
    return depth


def build_dual_tree(topo: Topology, root: int = 0, allowed: np.ndarray | None = None) -> DualTree:
    """BFS spanning tree of the dual graph.

    Parameters
    ----------
    allowed : (|E|,) bool, optional
        Interior edges the tree may cross (default: all interior edges).
    """
    mask = topo.interior if allowed is None else (allowed & topo.interior)
    eids = np.flatnonzero(mask)
    L, R = topo.edge_faces[eids, 0], topo.edge_faces[eids, 1]
    order, pred, pedge = _bfs_tree(topo.n_faces, L, R, eids, root)
    if order.shape[0] != topo.n_faces:
        raise InputError("the dual graph of the mesh is disconnected (more than one component?)")
    pred[root] = -1
    sign = np.zeros(topo.n_faces)
    nonroot = order[1:]
    sign[nonroot] = np.where(topo.edge_faces[pedge[nonroot], 0] == pred[nonroot], 1.0, -1.0)
    depth = _bfs_depth(order, pred)
    # a stable sort of small integers: numpy's radix sort (the same permutation)
    key = depth.astype(np.int16) if depth.max() < 2**15 else depth
    by_depth = np.argsort(key, kind="stable")
    bounds = np.searchsorted(depth[by_depth], np.arange(depth.max() + 2))
    levels = tuple(by_depth[bounds[i] : bounds[i + 1]] for i in range(depth.max() + 1))
    return DualTree(root, order.astype(np.int64), pred, pedge, sign, levels)


def generator_cycles(topo: Topology) -> sp.csr_matrix:
    """``2g`` dual homology generators as a signed cycle matrix ``G`` ``(2g, |E|)``.

    ``G[c, e] = +1`` when cycle ``c`` crosses interior edge ``e`` from ``L(e)`` to
    ``R(e)``, ``−1`` when it crosses ``R → L``, 0 otherwise.
    """
    nV = topo.n_vertices
    # contract every boundary loop to one node: node id nV + loop
    node = np.arange(nV, dtype=np.int64)
    bmask = topo.vertex_loop >= 0
    node[bmask] = nV + topo.vertex_loop[bmask]
    n_nodes = nV + topo.n_boundary_loops
    eids = np.flatnonzero(topo.interior)
    a, b = node[topo.edges[eids, 0]], node[topo.edges[eids, 1]]
    root = int(node[0])
    _order, _, pedge = _bfs_tree(n_nodes, a, b, eids, root)
    in_primal = np.zeros(topo.n_edges, dtype=bool)
    in_primal[pedge[pedge >= 0]] = True
    dual = build_dual_tree(topo, 0, allowed=~in_primal)
    in_dual = np.zeros(topo.n_edges, dtype=bool)
    in_dual[dual.parent_edge[dual.parent_edge >= 0]] = True
    leftover = np.flatnonzero(topo.interior & ~in_primal & ~in_dual)
    expected = 2 * topo.genus
    if leftover.shape[0] != expected:
        raise InputError(
            f"tree-cotree left {leftover.shape[0]} edges, expected 2g = {expected}: "
            "the mesh is not a connected oriented manifold"
        )
    depth = np.zeros(topo.n_faces, dtype=np.int64)
    for i, lev in enumerate(dual.levels):
        depth[lev] = i
    rows, cols, vals = [], [], []
    for c, e in enumerate(leftover):
        L, R = topo.edge_faces[e]
        cyc = {int(e): 1.0}
        # walk L and R up to their common ancestor; the cycle is L -e-> R -> ... -> L
        u, w = int(R), int(L)
        up_from_R: list[tuple[int, float]] = []  # edges crossed going from R toward the root
        up_from_L: list[tuple[int, float]] = []
        while u != w:
            if depth[u] >= depth[w]:
                up_from_R.append((int(dual.parent_edge[u]), -dual.sign[u]))
                u = int(dual.parent[u])
            else:
                up_from_L.append((int(dual.parent_edge[w]), dual.sign[w]))
                w = int(dual.parent[w])
        # moving child -> parent crosses the tree edge against `sign`; parent -> child with it
        for edge, s in up_from_R + up_from_L:
            cyc[edge] = cyc.get(edge, 0.0) + s
        for edge, s in cyc.items():
            if s != 0.0:
                rows.append(c)
                cols.append(edge)
                vals.append(s)
    return sp.csr_matrix(
        (np.asarray(vals, dtype=float), (rows, cols)), shape=(expected, topo.n_edges)
    )
