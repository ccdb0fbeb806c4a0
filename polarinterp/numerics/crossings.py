r"""Where singularities cross the generator cycles, frame by frame.

When index :math:`I` moves from vertex ``a`` to vertex ``b`` over primal edge ``e``, the
connection of a field that changes *continuously* changes by
:math:`\tfrac{2π}{N} I χ_e` plus a small closed 1-form (:math:`χ_e` is 1 on dual edge
``e`` and 0 elsewhere, signed by ``d0[e, b]``): principal matching's branch moves
across ``e``. The period of that change around a dual generator cycle ``c`` is
:math:`\tfrac{2π}{N} I\, G_{ce}\, d_0[e, b]`, so the generator index numerator
:math:`I_c` must change by :math:`I\, G_{ce}\, d_0[e, b]` in the same frame. Summed
along everything that moved between two frames, that is :math:`G x` for the integer
1-chain :math:`x` (flow of index numerators on primal edges, canonical orientation
``a < b``) whose boundary is the change of the index configuration.

:func:`generator_crossings` finds ``x`` for every step from the prescribed indices
alone (any splatter): the units that left a site are matched to the units that arrived
by a minimum-cost assignment of shortest edge paths (graph :math:`W_1`), on the vertex
graph with every boundary loop contracted to one node (a loop's budget sits at the
node: index spread along a loop by eq. 6 moves continuously and takes no integer).
Assigned paths may differ from the true motion only by short cycles, which cross every
generator as often in one direction as in the other, as long as no single step moves
index further than half the shortest non-contractible loop. The cumulative counts
:math:`C^k` (``C^0 = 0``) are what eq. 7's integers must follow
(:mod:`polarinterp.plugins.generator_solver`): :math:`I^k = I^0 + C^k` unless the
keyframes force more, :math:`F = I^n - I^0 - C^n \ne 0` (``forced_changes``).

Used by the runner (the crossings it passes as ``GeneratorProblem.crossings`` and the
forced changes it reports, whatever the solver) and by the splatter's
``generator_changes: pair``, which sizes its handle pairs by the forced changes
(:mod:`polarinterp.numerics.handle_pairs`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import SolverError
from polarinterp.mesh import TriMesh

__all__ = ["ContractedGraph", "contracted_graph", "forced_changes", "generator_crossings",
           "step_chain"]


@dataclass(frozen=True, eq=False)
class ContractedGraph:
    """The vertex graph with every boundary loop contracted to one node.

    Attributes
    ----------
    node : (|V|,) int64
        Node of each vertex: the vertex itself, or ``|V| + loop`` on a boundary.
    weights : (n_nodes, n_nodes) sparse CSR
        Symmetric edge lengths (the shortest of parallel edges; no self-loops).
    edge_id : (n_nodes, n_nodes) sparse CSR
        ``1 +`` the mesh edge behind each graph edge.
    """

    node: np.ndarray
    weights: sp.csr_matrix
    edge_id: sp.csr_matrix

    @property
    def n_nodes(self) -> int:
        """``|V| + |B|``."""
        return int(self.weights.shape[0])


def contracted_graph(mesh: TriMesh) -> ContractedGraph:
    """The mesh's :class:`ContractedGraph` (built once per mesh, cached)."""

    def build() -> ContractedGraph:
        t = mesh.topology
        nV = mesh.n_vertices
        node = np.arange(nV, dtype=np.int64)
        b = t.vertex_loop >= 0
        node[b] = nV + t.vertex_loop[b]
        E = t.edges
        a, c = node[E[:, 0]], node[E[:, 1]]
        length = np.linalg.norm(mesh.V[E[:, 0]] - mesh.V[E[:, 1]], axis=1)
        keep = np.flatnonzero(a != c)
        lo, hi = np.minimum(a[keep], c[keep]), np.maximum(a[keep], c[keep])
        order = np.lexsort((length[keep], hi, lo))
        lo, hi, eid = lo[order], hi[order], keep[order]
        first = np.ones(lo.size, dtype=bool)
        first[1:] = (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1])
        lo, hi, eid = lo[first], hi[first], eid[first]
        n = nV + t.n_boundary_loops
        rows, cols = np.concatenate([lo, hi]), np.concatenate([hi, lo])
        # a zero length would vanish from the sparse graph: floor it
        w = np.maximum(length[eid], 1e-12 * max(float(length.max(initial=0.0)), 1.0))
        W = sp.csr_matrix((np.concatenate([w, w]), (rows, cols)), shape=(n, n))
        ids = np.concatenate([eid, eid]).astype(np.float64) + 1.0
        Eid = sp.csr_matrix((ids, (rows, cols)), shape=(n, n))
        return ContractedGraph(node, W, Eid)

    return mesh.cached("crossings.contracted_graph", build)


def _node_change(mesh: TriMesh, dv: np.ndarray, db: np.ndarray) -> np.ndarray:
    """Per-node change of index numerators (interior vertices, then loops)."""
    d = np.zeros(mesh.n_vertices + mesh.n_boundary_loops, dtype=np.int64)
    inner = mesh.topology.vertex_loop < 0
    d[: mesh.n_vertices][inner] = np.asarray(dv, dtype=np.int64)[inner]
    d[mesh.n_vertices :] = np.asarray(db, dtype=np.int64)
    return d


def step_chain(
    mesh: TriMesh, vertex_change: np.ndarray, budget_change: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """An integer 1-chain moving index from where it left to where it arrived.

    Parameters
    ----------
    mesh : TriMesh
    vertex_change : (|V|,) int
        Change of the interior-vertex index numerators over one step (boundary
        vertices are ignored: their index is the loop's).
    budget_change : (|B|,) int
        Change of the loop budgets.

    Returns
    -------
    edges : (m,) int64
        Mesh edges of the chain.
    flow : (m,) int64
        Index numerators carried along each edge in its canonical direction
        (``edges[:, 0] → edges[:, 1]``); its boundary is the change.

    Raises
    ------
    SolverError
        The change does not sum to zero (the index theorem fails in one frame).
    """
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse.csgraph import dijkstra

    g = contracted_graph(mesh)
    d = _node_change(mesh, vertex_change, budget_change)
    if int(d.sum()) != 0:
        raise SolverError(f"the index change of a step sums to {int(d.sum())}, not 0")
    neg, pos = np.flatnonzero(d < 0), np.flatnonzero(d > 0)
    if neg.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    src = np.repeat(neg, -d[neg])
    dst = np.repeat(pos, d[pos])
    row = np.searchsorted(neg, src)
    # search balls that grow until every unit can be assigned (steps are short)
    limit = 8.0 * float(np.mean(g.weights.data))
    total = float(g.weights.data.sum())
    while True:
        dist, pred = dijkstra(g.weights, indices=neg, return_predecessors=True, limit=limit)
        cost = dist[row][:, dst]
        try:
            r, c = linear_sum_assignment(cost)
            break
        except ValueError:  # no assignment within the balls
            if not np.isfinite(limit):
                raise SolverError("index moved between disconnected parts of the mesh") from None
            limit = np.inf if limit > total else 4.0 * limit
    E = mesh.topology.edges
    flow: dict[int, int] = {}
    for i, j in zip(r, c, strict=True):
        s, v = int(src[i]), int(dst[j])
        p = pred[row[i]]
        while v != s:
            u = int(p[v])
            e = int(g.edge_id[u, v]) - 1
            step = 1 if g.node[E[e, 0]] == u else -1
            flow[e] = flow.get(e, 0) + step
            v = u
    edges = np.array(sorted(k for k, f in flow.items() if f != 0), dtype=np.int64)
    return edges, np.array([flow[int(e)] for e in edges], dtype=np.int64)


def generator_crossings(
    mesh: TriMesh, vertex_indices: np.ndarray, boundary_budget: np.ndarray
) -> np.ndarray:
    """Cumulative generator crossings ``C^k`` of a sequence of prescribed indices.

    Parameters
    ----------
    mesh : TriMesh
    vertex_indices : (n+1, |V|) int
        Interior-vertex index numerators per frame.
    boundary_budget : (n+1, |B|) int
        Loop index numerators per frame.

    Returns
    -------
    (n+1, 2g) int64
        ``C^0 = 0``; ``C^{k+1} - C^k = G x_k`` for the step's chain
        :func:`step_chain`. Generator index numerators that follow the singularities
        are ``I^0 + C^k``.
    """
    vi = np.asarray(vertex_indices, dtype=np.int64)
    bb = np.asarray(boundary_budget, dtype=np.int64).reshape(vi.shape[0], -1)
    ng = 2 * mesh.genus
    C = np.zeros((vi.shape[0], ng), dtype=np.int64)
    if ng == 0:
        return C
    G = mesh.generators.tocsc()
    for k in range(vi.shape[0] - 1):
        dv, db = vi[k + 1] - vi[k], bb[k + 1] - bb[k]
        step = np.zeros(ng, dtype=np.int64)
        if dv.any() or db.any():
            edges, flow = step_chain(mesh, dv, db)
            if edges.size:
                step = np.rint(G[:, edges] @ flow.astype(float)).astype(np.int64)
        C[k + 1] = C[k] + step
    return C


def forced_changes(
    indices: np.ndarray, crossings: np.ndarray, *, first_frame: int = 0
) -> list[dict[str, int]]:
    """Generator index changes that no crossing explains.

    Parameters
    ----------
    indices : (n+1, 2g) int
        Generator index numerators per frame.
    crossings : (n+1, 2g) int
        :func:`generator_crossings` of the same frames.
    first_frame : int
        Global number of row 0.

    Returns
    -------
    list of dict
        ``{"frame": k, "cycle": c, "amount": a}``: between frames ``k − 1`` and ``k``
        the index of cycle ``c`` changed by ``a`` more than the crossings did.
    """
    J = np.asarray(indices, dtype=np.int64) - np.asarray(crossings, dtype=np.int64)
    dJ = np.diff(J, axis=0)
    return [
        {"frame": first_frame + int(k) + 1, "cycle": int(c), "amount": int(dJ[k, c])}
        for k, c in zip(*np.nonzero(dJ), strict=True)
    ]
