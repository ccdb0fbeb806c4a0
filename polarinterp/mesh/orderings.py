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
matter.

One nested dissection per mesh: the face graph's ordering is derived from the vertex
graph's (:func:`face_ordering`, ``O(|F| log |F|)``: 0.02 s at 100k faces against 0.41 s
for METIS on the face graph), not computed by METIS a second time. A vertex
separator of the surface induces a face separator (faces on its two sides share no
edge); the derived ordering keeps one of the two faces at every separator edge out of
the separator, so its fill is close to METIS's own: measured +3 to +7 % ``nnz(L+U)``
on the face Laplacian and the smoothest design's matrix (generated tori, the shared
real meshes; ``benchmarks/results/orderings.md``). ``OrderingStore(derive=False)``
orders the face graph by METIS as before.

The orderings are ``O(n)`` integers and the graphs ``O(nnz)``: they are kept
when factors are released or evicted (:class:`~polarinterp.mesh.factor_cache.FactorCache`)
and reported with them (``memory.factors.orderings``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["OrderingStore", "edge_graph", "face_keys", "face_ordering", "matrix_graph"]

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


def face_ordering(
    F: NDArray[np.int64],
    face_edges: NDArray[np.int64],
    edge_faces: NDArray[np.int64],
    vertex_perm: NDArray[np.int64],
) -> NDArray[np.int64]:
    """Fill-reducing ordering of the face graph from one of the vertex graph, shape (|F|,).

    Every face gets a *key vertex*, one of its own: with its vertices at positions
    ``p0 < p1 < p2`` in ``vertex_perm``, the first (``p0``) when the face across the edge
    opposite it has its third vertex later than ``p0`` (or there is no such face), else
    the second (``p1``). Faces are sorted by the position of their key, then by ``p1``,
    ``p2``, ``p0``. Of the two faces at an edge between two later vertices (a separator's
    edge) one keeps its earlier vertex's place and the other moves to the separator, so a
    separator of ``k`` edges costs about ``k`` faces, not the ``2k`` of the median rule or
    the ``4k`` of the faces touching it.

    Why it is a nested dissection: the keys of two faces sharing an edge are always
    related in the elimination tree of ``vertex_perm`` (one an ancestor of the other) —
    two vertices of one face are adjacent, and the two vertices opposite the shared
    edge are both ancestors of its earlier end unless one of them is its face's ``p0``
    keyed across that very edge, which the rule gives to one face only. So faces keyed
    into disjoint subtrees are never adjacent, as vertices in disjoint subtrees are not.
    Any permutation gives the same factorisation up to rounding; this one only decides
    the fill.

    Parameters
    ----------
    F : (|F|, 3) int
        Faces.
    face_edges : (|F|, 3) int
        ``face_edges[f, k]``: the edge ``F[f, k] → F[f, (k+1) % 3]``
        (:class:`~polarinterp.mesh.topology.Topology`).
    edge_faces : (|E|, 2) int
        The faces of each edge, ``-1`` for none.
    vertex_perm : (|V|,) int
        ``vertex_perm[i]``: the vertex eliminated ``i``-th.

    Returns
    -------
    (|F|,) int64
        ``perm[i]``: the face eliminated ``i``-th.
    """
    pos = np.empty(vertex_perm.size, dtype=np.int64)
    pos[vertex_perm] = np.arange(vertex_perm.size, dtype=np.int64)
    key, Ps = face_keys(F, face_edges, edge_faces, pos)
    return np.lexsort((Ps[:, 0], Ps[:, 2], Ps[:, 1], key)).astype(np.int64)


def face_keys(
    F: NDArray[np.int64],
    face_edges: NDArray[np.int64],
    edge_faces: NDArray[np.int64],
    pos: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The key of every face (:func:`face_ordering`) as a vertex position, shape (|F|,),
    and the face's vertex positions sorted, shape (|F|, 3).

    ``pos[v]``: the position of vertex ``v`` in the vertex ordering.
    """
    F = np.asarray(F, dtype=np.int64)
    nF = F.shape[0]
    P = pos[F]
    k0 = np.argmin(P, axis=1)
    f = np.arange(nF, dtype=np.int64)
    ef = edge_faces[face_edges[f, (k0 + 1) % 3]]  # the edge opposite the earliest vertex
    g = np.where(ef[:, 0] == f, ef[:, 1], ef[:, 0])
    Ps = np.sort(P, axis=1)
    across = P[np.maximum(g, 0)].sum(axis=1) - Ps[:, 1] - Ps[:, 2]
    first = (g < 0) | (Ps[:, 0] < across)
    return np.where(first, Ps[:, 0], Ps[:, 1]), Ps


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
    derived_from: str | None = None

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
    derive : bool
        Whether a graph registered with a derivation (the mesh's face graph:
        :func:`face_ordering`) is ordered from its source graph's ordering (one
        nested dissection per mesh) rather than by the backend's ``order``.
    """

    max_other: int = MAX_OTHER_GRAPHS
    derive: bool = True
    _registered: dict[str, tuple[int, Callable[[], sp.csr_matrix]]] = field(default_factory=dict)
    _derived: dict[str, tuple[str, Callable[[NDArray[np.int64]], NDArray[np.int64]]]] = field(
        default_factory=dict
    )
    _entries: list[_Ordering] = field(default_factory=list)
    _others: int = 0
    _lock: threading.RLock = field(default_factory=threading.RLock, repr=False, compare=False)

    def register(
        self,
        name: str,
        n: int,
        build: Callable[[], sp.csr_matrix],
        derive: tuple[str, Callable[[NDArray[np.int64]], NDArray[np.int64]]] | None = None,
    ) -> None:
        """A canonical graph on ``n`` nodes, built by ``build()`` (an :func:`edge_graph`)
        the first time a matrix of size ``n`` is ordered.

        ``derive = (source, fn)``: its ordering is ``fn(perm)`` of the registered graph
        ``source``'s ordering ``perm`` (computed then if it is not yet), while
        :attr:`derive` holds.
        """
        self._registered[name] = (int(n), build)
        if derive is not None:
            self._derived[name] = derive

    def register_mesh(self, mesh: Any) -> None:
        """Register a :class:`~polarinterp.mesh.trimesh.TriMesh`'s vertex graph
        (``"vertices"``: its edges) and face graph (``"faces"``: faces across an interior
        edge); built when first needed."""
        nV, nF = mesh.n_vertices, mesh.n_faces
        self.register("vertices", nV, lambda: edge_graph(nV, mesh.topology.edges))

        def faces() -> sp.csr_matrix:
            t = mesh.topology
            return edge_graph(nF, t.edge_faces[t.interior])

        def from_vertices(vertex_perm: NDArray[np.int64]) -> NDArray[np.int64]:
            t = mesh.topology
            return face_ordering(mesh.F, t.face_edges, t.edge_faces, vertex_perm)

        self.register("faces", nF, faces, derive=("vertices", from_vertices))

    def ordering(
        self, G: sp.csr_matrix, order: Callable[[sp.csr_matrix], NDArray[np.int64]]
    ) -> NDArray[np.int64]:
        """The ordering for a matrix with graph ``G`` (:func:`matrix_graph`), shape (n,).

        That of a stored graph containing ``G``; else that of the first registered graph
        of ``n`` nodes containing ``G`` (``order(graph)``, computed now); else
        ``order(G)``, stored as a graph of its own. Thread-safe: a graph asked for by two
        threads at once is ordered once (the second waits).
        """
        with self._lock:
            return self._ordering(G, order)

    def _ordering(
        self, G: sp.csr_matrix, order: Callable[[sp.csr_matrix], NDArray[np.int64]]
    ) -> NDArray[np.int64]:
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
                derivation = self._derived.get(name) if self.derive else None
                if derivation is not None:
                    src_name, derive = derivation
                    src = self._source(src_name, order)
                    if src is not None:
                        entry = self._add(name, S, lambda _, d=derive, p=src: d(p))
                        entry.derived_from = src_name
                        return entry.perm
                return self._add(name, S, order).perm
        self._others += 1
        entry = self._add(f"graph{self._others}:{n}", G, order)
        others = [e for e in self._entries if e.name.startswith("graph")]
        if len(others) > self.max_other:
            self._entries.remove(others[0])
        return entry.perm

    def _source(
        self, name: str, order: Callable[[sp.csr_matrix], NDArray[np.int64]]
    ) -> NDArray[np.int64] | None:
        """The ordering of the registered graph ``name``, computed now if it is not yet
        (then stored, as :meth:`ordering` would); ``None`` if there is no such graph."""
        for e in self._entries:
            if e.name == name:
                return e.perm
        if name not in self._registered:
            return None
        _, build = self._registered.pop(name)
        return self._add(name, build(), order).perm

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
        it; for a derived one, to derive it), ``builds`` (1), ``hits`` (later
        factorisations that reused it) and ``derived_from`` (the graph whose ordering it
        was derived from, :func:`face_ordering`; ``None`` for a nested dissection)."""
        return [
            {
                "name": e.name,
                "nodes": int(e.perm.size),
                "bytes": e.bytes,
                "seconds": e.seconds,
                "builds": e.builds,
                "hits": e.hits,
                "derived_from": e.derived_from,
            }
            for e in self._entries
        ]
