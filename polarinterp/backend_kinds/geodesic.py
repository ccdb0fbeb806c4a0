r"""Geodesic distances and vertex paths on a triangle mesh ("build once per mesh").

The problem
-----------
For a triangle mesh :math:`(V, F)` with :math:`V \in \mathbb{R}^{n_V\times 3}`,
:math:`F \in \mathbb{N}^{n_F\times 3}` and source set :math:`S`, compute

.. math::

    d_S(v) = \min_{s\in S} d_{\mathcal M}(s, v), \qquad v = 0, \dots, n_V - 1,

the (approximate) geodesic distance along the surface in mesh units, and vertex
paths :math:`s = p_0, p_1, \dots, p_k = t` where consecutive vertices share a mesh
edge. Backends differ in accuracy (exact MMP, heat method ~1%, Dijkstra on edges
several percent longer) and in what they provide (capabilities ``"distances"``,
``"paths"``, ``"exact"``, ``"polyline"``).

Usage: ``prepared = backend.prepare(V, F)`` once (precomputation, factorisations),
then any number of :meth:`PreparedGeodesic.distances`,
:meth:`PreparedGeodesic.distance_matrix` and :meth:`PreparedGeodesic.path` calls.

Paths from a distance field
---------------------------
Backends without their own path tracer use :func:`descent_path`: starting at the
target, step to the neighbour with the steepest descent of the source's distance
field, :math:`\arg\max_u (d(v)-d(u))/\ell_{vu}` over neighbours with
:math:`d(u) < d(v)`; if no neighbour descends (a spurious local minimum of an
approximate field) the rest is a Dijkstra edge path to the source. The result is
a vertex path whose length is at least the geodesic distance (it is snapped to
edges), typically a few percent above it.

One concept — the geodesic backend kind: its problem, its prepared solver and the
abstract backend — hence one module.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import scipy.sparse as sp

from polarinterp.backend_kinds.base import Backend, is_builtin_code, third_party_errors
from polarinterp.errors import InputError, PluginError
from polarinterp.usage import note

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GeodesicSolver",
    "PreparedGeodesic",
    "descent_path",
    "dijkstra_path",
    "edge_graph",
]


def edge_graph(
    V: NDArray[np.float64], F: NDArray[np.int64], edges: NDArray[np.int64] | None = None
) -> sp.csr_matrix:
    """Symmetric sparse (nV, nV) matrix of edge lengths of the mesh.

    Parameters
    ----------
    V : ndarray, shape (nV, 3)
    F : ndarray of int, shape (nF, 3)
    edges : ndarray of int, shape (nE, 2), optional
        The mesh's unique edges ``(lo, hi)``, ``lo < hi``, ordered by ``lo·nV + hi``
        (:attr:`polarinterp.mesh.topology.Topology.edges`), when the caller has them:
        the same matrix without finding them again from ``F`` (4-6x faster).

    Returns
    -------
    csr_matrix, shape (nV, nV)
        ``G[a, b]`` is the length of edge ``ab`` (mesh units), sorted indices.
    """
    nV = V.shape[0]
    if edges is None:
        e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]).astype(np.int64)
        e.sort(axis=1)
        key = np.unique(e[:, 0] * nV + e[:, 1])  # 1-D keys: ~6x faster than unique(axis=0)
        e = np.stack([key // nV, key % nV], axis=1)
    else:
        e = np.asarray(edges, dtype=np.int64)
    w = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    # a zero-length edge would vanish from the sparse graph: keep it tiny but present
    w = np.maximum(w, 1e-300)
    G = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(nV, nV))
    return (G + G.T).tocsr()


#: Shortest-path trees kept per prepared mesh for :func:`descent_path`'s fallback
#: (``|V|`` int32 each; the oldest is dropped beyond this many roots).
TAIL_TREES = 16


def dijkstra_path(
    G: sp.csr_matrix,
    source: int,
    target: int,
    trees: dict[int, NDArray[np.int32]] | None = None,
) -> NDArray[np.int64]:
    """Shortest edge path ``source -> target`` in the graph ``G`` (vertex indices).

    ``trees`` (optional) keeps the shortest-path tree of each ``target`` (Dijkstra's
    predecessors) for later calls with the same ``target`` on the same ``G``: the
    same path, one Dijkstra per target instead of one per call.
    """
    from scipy.sparse.csgraph import dijkstra

    if source == target:
        return np.array([source], dtype=np.int64)
    pred = None if trees is None else trees.get(int(target))
    if pred is None:
        _, pred = dijkstra(G, directed=False, indices=target, return_predecessors=True)
        if trees is not None:
            if len(trees) >= TAIL_TREES:
                trees.pop(next(iter(trees)))
            trees[int(target)] = pred
    out = [source]
    v = source
    while v != target:
        v = int(pred[v])
        if v < 0:
            raise InputError(f"geodesic path: vertices {source} and {target} are not connected")
        out.append(v)
    return np.asarray(out, dtype=np.int64)


def descent_path(
    G: sp.csr_matrix,
    d: NDArray[np.float64],
    source: int,
    target: int,
    trees: dict[int, NDArray[np.int32]] | None = None,
) -> NDArray[np.int64]:
    """Vertex path ``source -> target`` by steepest descent of ``d`` (see module notes).

    Parameters
    ----------
    G : csr_matrix, shape (nV, nV)
        Edge lengths (:func:`edge_graph`).
    d : ndarray, shape (nV,)
        Distance field of ``source``.
    source, target : int
    trees : dict, optional
        Shortest-path trees by root for the Dijkstra fallback (:func:`dijkstra_path`).

    Returns
    -------
    path : ndarray of int, shape (k,)
        ``path[0] == source``, ``path[-1] == target``, consecutive entries adjacent.
    """
    if not np.isfinite(d[target]):
        raise InputError(f"geodesic path: vertex {target} is not reachable from {source}")
    rev = [int(target)]
    seen = {int(target)}
    v = int(target)
    indptr, indices, data = G.indptr, G.indices, G.data
    at = d.item  # Python floats: the same IEEE arithmetic as the arrays, without their
    # per-call overhead (a step looks at ~6 neighbours; numpy's small-array calls cost
    # ~40 µs a step, hundreds of paths of tens of steps on a 60k-face mesh)
    source = int(source)
    while v != source:
        lo, hi = int(indptr[v]), int(indptr[v + 1])
        nb = indices[lo:hi].tolist()
        if source in nb:
            rev.append(source)
            break
        ln = data[lo:hi].tolist()
        dv = at(v)
        pick, best = -1, -np.inf
        for u, w in zip(nb, ln, strict=True):  # steepest unseen descent, first on ties
            du = at(u)
            if du < dv and u not in seen:
                drop = (dv - du) / w
                if pick < 0 or drop > best:
                    pick, best = u, drop
        if pick < 0:
            tail = dijkstra_path(G, v, source, trees)  # local minimum: finish on edges
            rev.extend(int(u) for u in tail[1:])
            break
        v = pick
        rev.append(v)
        seen.add(v)
    return np.asarray(rev[::-1], dtype=np.int64)


def _as_index_array(idx: int | Sequence[int] | NDArray, n: int, what: str) -> NDArray[np.int64]:
    a = np.atleast_1d(np.asarray(idx))
    if a.size == 0:
        raise InputError(f"geodesic: no {what} given")
    if not np.issubdtype(a.dtype, np.integer):
        raise InputError(f"geodesic: {what} must be integer vertex indices")
    a = a.astype(np.int64).ravel()
    if a.min() < 0 or a.max() >= n:
        bad = int(a[(a < 0) | (a >= n)][0])
        raise InputError(f"geodesic: {what} vertex {bad} out of range [0, {n})")
    return a


class PreparedGeodesic(ABC):
    """Per-mesh state of a geodesic backend (see module notes).

    Attributes
    ----------
    V : ndarray, shape (nV, 3)
    F : ndarray of int, shape (nF, 3)
    graph : csr_matrix, shape (nV, nV)
        Edge lengths.
    solver : str
        Backend name.
    """

    def __init__(self, V: NDArray[np.float64], F: NDArray[np.int64], solver: str) -> None:
        self.V = V
        self.F = F
        self.solver = solver
        self._graph: sp.csr_matrix | None = None
        self._edges: NDArray[np.int64] | None = None

    @property
    def graph(self) -> sp.csr_matrix:
        """``(nV, nV)`` edge lengths (:func:`edge_graph`), built on first use."""
        if self._graph is None:
            self._graph = edge_graph(self.V, self.F, self._edges)
            self._edges = None
        return self._graph

    @graph.setter
    def graph(self, graph: sp.csr_matrix) -> None:
        self._graph = graph

    def use_edges(self, edges: NDArray[np.int64]) -> None:
        """Build :attr:`graph` (if not yet built) from the mesh's unique edges, shape
        ``(nE, 2)`` as ``edges`` of :func:`edge_graph`: the same matrix, faster.

        ``polarinterp.numerics.geodesics.prepared_geodesic`` passes ``mesh.topology.edges``.
        """
        if self._graph is None:
            self._edges = np.asarray(edges, dtype=np.int64)

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return int(self.V.shape[0])

    def distances(self, sources: int | Sequence[int]) -> NDArray[np.float64]:
        """Distance from the nearest of ``sources`` to every vertex.

        Parameters
        ----------
        sources : int or sequence of int
            Source vertices (multi-source: the minimum over them).

        Returns
        -------
        d : ndarray, shape (nV,)
            In mesh units; 0 at the sources (approximately, for the heat method).
        """
        note("geodesic", self.solver, "distances")
        src = _as_index_array(sources, self.n_vertices, "sources")
        with third_party_errors(self, f"geodesic backend '{self.solver}'", "distances"):
            d = self._distances(src)
        if not is_builtin_code(self):
            d = self.checked_fields(d, (self.n_vertices,), "distances")
        return d

    def distance_matrix(
        self, sources: Sequence[int] | NDArray, targets: Sequence[int] | NDArray
    ) -> NDArray[np.float64]:
        """Pairwise distances, shape ``(len(sources), len(targets))``."""
        s = _as_index_array(sources, self.n_vertices, "sources")
        t = _as_index_array(targets, self.n_vertices, "targets")
        note("geodesic", self.solver, "distance_matrix")
        with third_party_errors(self, f"geodesic backend '{self.solver}'", "distance matrix"):
            D = self._distance_matrix(s, t)
        if not is_builtin_code(self):
            D = self.checked_fields(D, (s.size, t.size), "distance matrix")
        return D

    def path(self, source: int, target: int) -> NDArray[np.int64]:
        """Vertex path from ``source`` to ``target``.

        Returns
        -------
        path : ndarray of int, shape (k,)
            ``path[0] == source``, ``path[-1] == target``; consecutive vertices share
            a mesh edge; no vertex repeats.
        """
        s = int(_as_index_array(source, self.n_vertices, "source")[0])
        t = int(_as_index_array(target, self.n_vertices, "target")[0])
        note("geodesic", self.solver, "path")
        if s == t:
            return np.array([s], dtype=np.int64)
        with third_party_errors(self, f"geodesic backend '{self.solver}'", "path"):
            p = self._path(s, t)
        if not is_builtin_code(self):
            p = self._checked_path(p, s, t)
        return p

    # -- what a third-party backend returns, checked (a built-in's is trusted) -----------
    def checked_fields(self, d: object, shape: tuple[int, ...], what: str) -> NDArray[np.float64]:
        """``d`` as float64 of ``shape`` with no NaN (``inf``: unreachable), or a
        :class:`PluginError` naming the backend (also for a plugin's batched
        ``distance_fields``, which :class:`~polarinterp.numerics.geodesics.SiteGeodesics`
        checks through it)."""
        label = f"geodesic backend '{self.solver}'"
        a = np.asarray(d) if d is not None else None
        if a is None or a.shape != shape:
            got = "None" if a is None else f"shape {a.shape}"
            raise PluginError(f"{label}: its {what} returned {got}, expected shape {shape}")
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise PluginError(f"{label}: its {what} returned dtype {a.dtype}, expected real "
                              "numbers")  # fmt: skip
        a = a.astype(np.float64, copy=False)
        bad = np.isnan(a) | (a == -np.inf)
        if bad.any():
            at = np.unravel_index(int(np.argmax(bad)), shape)
            raise PluginError(f"{label}: its {what} returned {a[at]} at {tuple(map(int, at))} "
                              "(distances are numbers, inf where unreachable)")  # fmt: skip
        return a

    def _checked_path(self, p: object, source: int, target: int) -> NDArray[np.int64]:
        """``p`` as an int64 vertex path ``source → target`` along mesh edges, or a
        :class:`PluginError` naming the backend and what is wrong."""
        label = f"geodesic backend '{self.solver}': its path {source} -> {target}"
        a = np.asarray(p) if p is not None else None
        if a is None or a.ndim != 1 or a.size < 2:
            got = "None" if a is None else f"shape {a.shape}"
            raise PluginError(f"{label} is {got}, expected vertex indices (k >= 2,)")
        if not np.issubdtype(a.dtype, np.integer):
            raise PluginError(f"{label} has dtype {a.dtype}, expected vertex indices")
        a = a.astype(np.int64, copy=False)
        if int(a[0]) != source or int(a[-1]) != target:
            raise PluginError(f"{label} runs from {int(a[0])} to {int(a[-1])}")
        if a.min() < 0 or a.max() >= self.n_vertices:
            raise PluginError(f"{label} has a vertex out of range [0, {self.n_vertices})")
        joined = np.asarray(self.graph[a[:-1], a[1:]]).ravel() > 0
        if not joined.all():
            k = int(np.argmin(joined))
            raise PluginError(f"{label} steps from {int(a[k])} to {int(a[k + 1])}, which share "
                              "no edge")  # fmt: skip
        if np.unique(a).size != a.size:
            raise PluginError(f"{label} visits a vertex twice")
        return a

    @property
    def paths_from_fields(self) -> bool:
        """Whether :meth:`path` descends the source's distance field (see
        :meth:`path_from_field`)."""
        return type(self)._path is PreparedGeodesic._path

    def path_from_field(
        self, d: NDArray[np.float64], source: int, target: int
    ) -> NDArray[np.int64]:
        """The vertex path ``source → target`` given the distance field of ``source``.

        For backends whose paths descend the source's distance field (the default
        ``_path``: ``heat``, ``heat-igl``, ``heat-native``) this is :meth:`path` without
        recomputing the field, for a caller that already holds it (e.g.
        :class:`~polarinterp.numerics.geodesics.SiteGeodesics`' cache). Backends that
        trace their own paths (``exact``, ``edge-flip``, ``dijkstra``) ignore ``d``.

        Parameters
        ----------
        d : ndarray, shape (nV,)
            ``distances(source)`` (mesh units).
        source, target : int

        Returns
        -------
        path : ndarray of int, shape (m,)
            As :meth:`path`.
        """
        if not self.paths_from_fields:
            return self.path(source, target)
        s = int(_as_index_array(source, self.n_vertices, "source")[0])
        t = int(_as_index_array(target, self.n_vertices, "target")[0])
        note("geodesic", self.solver, "path")
        if s == t:
            return np.array([s], dtype=np.int64)
        return descent_path(self.graph, np.asarray(d, dtype=np.float64), s, t, self._trees())

    def _trees(self) -> dict[int, NDArray[np.int32]]:
        """The Dijkstra trees of :func:`descent_path`'s fallback on this mesh."""
        return self.__dict__.setdefault("_dijkstra_trees", {})

    # -- backend hooks ---------------------------------------------------------------
    @abstractmethod
    def _distances(self, sources: NDArray[np.int64]) -> NDArray[np.float64]:
        """Backend hook: the multi-source distance field.

        Parameters
        ----------
        sources : ndarray of int64, shape (s,)
            Validated vertex indices (at least one).

        Returns
        -------
        d : ndarray, shape (nV,)
            Distance to the nearest source, mesh units (``inf`` where unreachable).
        """

    def _distance_matrix(
        self, sources: NDArray[np.int64], targets: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        return np.stack([self._distances(np.array([s]))[targets] for s in sources])

    def _path(self, source: int, target: int) -> NDArray[np.int64]:
        return descent_path(
            self.graph, self._distances(np.array([source])), source, target, self._trees()
        )


class GeodesicSolver(Backend):
    """Abstract geodesic backend (``kind = "geodesic"``)."""

    kind: ClassVar[str] = "geodesic"

    def prepare(self, V: ArrayLike, F: ArrayLike) -> PreparedGeodesic:
        """Precompute everything for one mesh.

        Parameters
        ----------
        V : array_like, shape (nV, 3)
            Vertex positions.
        F : array_like of int, shape (nF, 3)
            Triangles (indices into ``V``).

        Returns
        -------
        PreparedGeodesic

        Raises
        ------
        InputError
            Wrong shapes, non-finite positions or out-of-range face indices.
        """
        Vn = np.ascontiguousarray(V, dtype=np.float64)
        Fa = np.asarray(F)
        if Vn.ndim != 2 or Vn.shape[1] != 3 or Vn.shape[0] == 0:
            raise InputError(f"geodesic backend '{self.name}': V must be (nV, 3), got {Vn.shape}")
        if not np.all(np.isfinite(Vn)):
            raise InputError(f"geodesic backend '{self.name}': V has non-finite coordinates")
        if Fa.ndim != 2 or Fa.shape[1] != 3 or Fa.shape[0] == 0:
            raise InputError(f"geodesic backend '{self.name}': F must be (nF, 3), got {Fa.shape}")
        if not np.issubdtype(Fa.dtype, np.integer):
            raise InputError(f"geodesic backend '{self.name}': F must hold integer indices")
        Fn = np.ascontiguousarray(Fa, dtype=np.int64)
        note("geodesic", self.name, "prepare")
        if Fn.min() < 0 or Fn.max() >= Vn.shape[0]:
            bad = int(np.flatnonzero((Fn < 0).any(1) | (Fn >= Vn.shape[0]).any(1))[0])
            raise InputError(
                f"geodesic backend '{self.name}': face {bad} has an index out of range"
            )
        with third_party_errors(self, f"geodesic backend '{self.name}'", "preparation"):
            return self._prepare(Vn, Fn)

    @abstractmethod
    def _prepare(self, V: NDArray[np.float64], F: NDArray[np.int64]) -> PreparedGeodesic:
        """Backend hook: the per-mesh precomputation.

        Parameters
        ----------
        V : ndarray, shape (nV, 3)
            Validated, finite, C-contiguous float64 positions.
        F : ndarray of int64, shape (nF, 3)
            Validated triangles.

        Returns
        -------
        PreparedGeodesic
            A subclass implementing :meth:`PreparedGeodesic._distances` (and, to trace
            paths otherwise than by descending the distance field, ``_path``).
        """
