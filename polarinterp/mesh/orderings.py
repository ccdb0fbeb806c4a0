"""Fill-reducing orderings of one mesh's sparsity graphs, each computed once.

The direct factorisations of a mesh share two graphs: the vertex graph (``Δ0``, the
heat method's ``M + tΔ`` and their pinned blocks) and the face graph (the smoothest
design's connection Laplacian and, on a closed mesh, the face Laplacian of eq. 8). A
nested-dissection ordering costs as much as a fifth of a factorisation (0.2–0.4 s at
100k faces, seconds at 1M), so an :class:`OrderingStore` keeps one ordering per graph:
a backend that orders its matrices (``scipy-metis``) asks
:meth:`OrderingStore.ordering` with the graph of its matrix and gets the ordering of
the stored graph that *contains* it.

Why containment, not equality: the matrices on one graph differ in which entries are
numerically zero — the heat method's unclamped cotan Laplacian has an exact zero
where two opposite angles sum to π/2 and ``Δ0`` clamps that weight to ``1e-5`` — so
hashing each matrix's pattern (the previous scheme) ordered the vertex graph twice.
An ordering is a permutation: any ordering gives the same factorisation up to
rounding; a supergraph's ordering is what keeps the fill low when the matrix lacks a
few of its edges. A matrix whose graph is not contained in a stored one (another mesh,
another graph) gets an ordering of its own graph, stored in turn; it never reuses one
made for a graph it is not part of.

The mesh registers its canonical graphs (:meth:`OrderingStore.register`: the vertex
graph of its edges, the face graph of its interior edges), built only when a matrix
of that size is ordered, so the order in which factorisations are built does not
matter. The orderings are ``O(n)`` integers and the graphs ``O(nnz)``: they are kept
when factors are released or evicted (:class:`~polarinterp.mesh.factor_cache.FactorCache`)
and reported with them (``memory.factors.orderings``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["OrderingStore", "edge_graph", "matrix_graph"]

#: Orderings of graphs that no registered graph contains, kept per store (oldest dropped).
MAX_OTHER_GRAPHS = 8


def edge_graph(n: int, pairs: NDArray[np.int64]) -> sp.csr_matrix:
    """Symmetric adjacency pattern ``(n, n)`` of the undirected ``pairs`` ``(m, 2)``.

    Sorted indices, no diagonal, ``int8`` ones as data.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    off = pairs[:, 0] != pairs[:, 1]
    r, c = pairs[off, 0], pairs[off, 1]
    G = sp.csr_matrix(
        (np.ones(2 * r.size, dtype=np.int8), (np.concatenate([r, c]), np.concatenate([c, r]))),
        shape=(n, n),
    )
    G.sum_duplicates()
    G.data[:] = 1
    G.sort_indices()
    return G


def matrix_graph(A: sp.spmatrix | sp.sparray) -> sp.csr_matrix:
    """Graph of a square sparse ``A``: the off-diagonal pattern of its non-zero entries,
    symmetrised (``|A| + |A|ᵀ``), as :func:`edge_graph` builds it."""
    C = sp.csr_matrix(A, copy=True)
    C.sum_duplicates()
    n = C.shape[0]
    rows = np.repeat(np.arange(n, dtype=C.indices.dtype), np.diff(C.indptr))
    C.data = ((C.data != 0) & (rows != C.indices)).astype(np.int8)
    C.eliminate_zeros()
    G = sp.csr_matrix(C + C.T)
    G.data[:] = 1
    G.sort_indices()
    return G


def _contains(S: sp.csr_matrix, G: sp.csr_matrix) -> bool:
    """Whether the pattern of ``G`` is part of that of ``S`` (both from :func:`edge_graph`)."""
    if S.shape != G.shape or G.nnz > S.nnz:
        return False
    if G.nnz == S.nnz:
        return bool(np.array_equal(S.indptr, G.indptr) and np.array_equal(S.indices, G.indices))
    return int(G.multiply(S).nnz) == G.nnz


@dataclass
class _Ordering:
    name: str
    graph: sp.csr_matrix
    perm: NDArray[np.int64]
    seconds: float
    builds: int = 1
    hits: int = 0

    @property
    def bytes(self) -> int:
        g = self.graph
        return int(self.perm.nbytes + g.indptr.nbytes + g.indices.nbytes + g.data.nbytes)


@dataclass
class OrderingStore:
    """Orderings by graph for one mesh (see the module notes).

    Attributes
    ----------
    max_other : int
        How many orderings of unregistered graphs are kept (oldest dropped first).
    """

    max_other: int = MAX_OTHER_GRAPHS
    _registered: dict[str, tuple[int, Callable[[], sp.csr_matrix]]] = field(default_factory=dict)
    _entries: list[_Ordering] = field(default_factory=list)
    _others: int = 0

    def register(self, name: str, n: int, build: Callable[[], sp.csr_matrix]) -> None:
        """A canonical graph on ``n`` nodes, built by ``build()`` (an :func:`edge_graph`)
        the first time a matrix of size ``n`` is ordered."""
        self._registered[name] = (int(n), build)

    def register_mesh(self, mesh: Any) -> None:
        """Register a :class:`~polarinterp.mesh.trimesh.TriMesh`'s vertex graph
        (``"vertices"``: its edges) and face graph (``"faces"``: faces across an interior
        edge); built when first needed."""
        nV, nF = mesh.n_vertices, mesh.n_faces
        self.register("vertices", nV, lambda: edge_graph(nV, mesh.topology.edges))

        def faces() -> sp.csr_matrix:
            t = mesh.topology
            return edge_graph(nF, t.edge_faces[t.interior])

        self.register("faces", nF, faces)

    def ordering(
        self, G: sp.csr_matrix, order: Callable[[sp.csr_matrix], NDArray[np.int64]]
    ) -> NDArray[np.int64]:
        """The ordering for a matrix with graph ``G`` (:func:`matrix_graph`), shape (n,).

        That of a stored graph containing ``G``; else that of the first registered graph
        of ``n`` nodes containing ``G`` (``order(graph)``, computed now); else
        ``order(G)``, stored as a graph of its own.
        """
        n = G.shape[0]
        for e in self._entries:
            if _contains(e.graph, G):
                e.hits += 1
                return e.perm
        for name, (size, build) in list(self._registered.items()):
            if size != n:
                continue
            S = build()
            if _contains(S, G):
                del self._registered[name]
                return self._add(name, S, order).perm
        self._others += 1
        entry = self._add(f"graph{self._others}:{n}", G, order)
        others = [e for e in self._entries if e.name.startswith("graph")]
        if len(others) > self.max_other:
            self._entries.remove(others[0])
        return entry.perm

    def _add(
        self, name: str, G: sp.csr_matrix, order: Callable[[sp.csr_matrix], NDArray[np.int64]]
    ) -> _Ordering:
        t0 = time.perf_counter()
        perm = np.asarray(order(G), dtype=np.int64)
        entry = _Ordering(name, G, perm, time.perf_counter() - t0)
        self._entries.append(entry)
        return entry

    @property
    def bytes(self) -> int:
        """Bytes held: the orderings and the graphs they were made for."""
        return sum(e.bytes for e in self._entries)

    def report(self) -> list[dict]:
        """Every stored ordering: ``name``, ``nodes``, ``bytes``, ``seconds`` (to compute
        it), ``builds`` (1) and ``hits`` (later factorisations that reused it)."""
        return [
            {
                "name": e.name,
                "nodes": int(e.perm.size),
                "bytes": e.bytes,
                "seconds": e.seconds,
                "builds": e.builds,
                "hits": e.hits,
            }
            for e in self._entries
        ]
