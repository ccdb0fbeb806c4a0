"""Combinatorial topology of an oriented manifold triangle mesh.

Conventions (``docs/conventions.md``): edges are stored once with canonical orientation
``a < b``. The *left* face ``L(e)`` holds the half-edge ``a → b``, the *right*
face ``R(e)`` holds ``b → a``. Interior edges have both, boundary edges only one
(``-1`` marks the missing face). Boundary loops are ordered along the half-edges
of their faces (the surface lies to the left when walking a loop), each loop
starts at its smallest vertex, and loops are sorted by that vertex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from polarinterp.errors import InputError


@dataclass(frozen=True, eq=False)
class Topology:
    """Edges, edge–face incidence and boundary loops of a triangle mesh.

    Attributes
    ----------
    n_vertices, n_faces : int
    edges : (|E|, 2) int64
        Vertex pairs ``(a, b)`` with ``a < b``.
    edge_faces : (|E|, 2) int64
        ``[L(e), R(e)]``; ``-1`` where the edge has no such face.
    face_edges : (|F|, 3) int64
        ``face_edges[f, k]`` is the edge of half-edge ``F[f, k] → F[f, (k+1) % 3]``.
    face_edge_signs : (|F|, 3) int8
        ``+1`` where that half-edge runs ``a → b`` (f is the left face), else ``-1``.
    interior : (|E|,) bool
        Edges with two faces.
    boundary_loops : tuple of (n_b,) int64 arrays
        Ordered boundary loops (see module docstring).
    vertex_loop : (|V|,) int64
        Loop id of each boundary vertex, ``-1`` for interior vertices.
    """

    n_vertices: int
    n_faces: int
    edges: np.ndarray
    edge_faces: np.ndarray
    face_edges: np.ndarray
    face_edge_signs: np.ndarray
    interior: np.ndarray
    boundary_loops: tuple[np.ndarray, ...]
    vertex_loop: np.ndarray

    @property
    def n_edges(self) -> int:
        """Number of edges ``|E|``."""
        return int(self.edges.shape[0])

    @property
    def euler_characteristic(self) -> int:
        """``χ = |V| − |E| + |F|``."""
        return self.n_vertices - self.n_edges + self.n_faces

    @property
    def n_boundary_loops(self) -> int:
        """Number of boundary loops ``|B|``."""
        return len(self.boundary_loops)

    @property
    def genus(self) -> int:
        """Genus ``g`` from ``χ = 2 − 2g − |B|`` (one connected component)."""
        two_g = 2 - self.euler_characteristic - self.n_boundary_loops
        return two_g // 2

    @property
    def boundary_vertex_mask(self) -> np.ndarray:
        """(|V|,) bool: vertices on a boundary loop."""
        return self.vertex_loop >= 0


def build_topology(F: np.ndarray, n_vertices: int) -> Topology:
    """Build the :class:`Topology` of a validated oriented manifold mesh.

    Parameters
    ----------
    F : (|F|, 3) int array
        Faces, counter-clockwise.
    n_vertices : int
        ``|V|``.

    Raises
    ------
    InputError
        If an edge has more than two faces or two faces traverse it in the same
        direction (the mesh should have been validated first).
    """
    F = np.asarray(F, dtype=np.int64)
    nF = F.shape[0]
    tails = F.reshape(-1)
    heads = F[:, [1, 2, 0]].reshape(-1)
    lo = np.minimum(tails, heads)
    hi = np.maximum(tails, heads)
    key = lo * np.int64(n_vertices) + hi
    uniq, first, inverse, counts = np.unique(
        key, return_index=True, return_inverse=True, return_counts=True
    )
    if counts.max(initial=0) > 2:
        e = int(np.argmax(counts > 2))
        raise InputError(
            f"non-manifold edge ({lo[first[e]]}, {hi[first[e]]}) is shared by {counts[e]} faces"
        )
    nE = uniq.shape[0]
    edges = np.stack([lo[first], hi[first]], axis=1)
    forward = tails < heads  # half-edge runs a -> b: its face is the left face
    face_of_half = np.repeat(np.arange(nF, dtype=np.int64), 3)
    edge_faces = np.full((nE, 2), -1, dtype=np.int64)
    side = np.where(forward, 0, 1)
    # detect two half-edges on the same side (inconsistent orientation)
    slot = inverse * 2 + side
    slot_counts = np.bincount(slot, minlength=2 * nE)
    if slot_counts.max(initial=0) > 1:
        s = int(np.argmax(slot_counts > 1))
        e = s // 2
        a, b = edges[e]
        fs = face_of_half[slot == s]
        raise InputError(
            f"inconsistent orientation: faces {fs[0]} and {fs[1]} both traverse edge ({a}, {b}) "
            "in the same direction"
        )
    edge_faces[inverse, side] = face_of_half
    face_edges = inverse.reshape(nF, 3)
    face_edge_signs = np.where(forward, 1, -1).astype(np.int8).reshape(nF, 3)
    interior = (edge_faces[:, 0] >= 0) & (edge_faces[:, 1] >= 0)
    loops, vertex_loop = _boundary_loops(tails, heads, inverse, interior, n_vertices)
    return Topology(
        n_vertices=int(n_vertices),
        n_faces=int(nF),
        edges=edges,
        edge_faces=edge_faces,
        face_edges=face_edges,
        face_edge_signs=face_edge_signs,
        interior=interior,
        boundary_loops=loops,
        vertex_loop=vertex_loop,
    )


def _boundary_loops(
    tails: np.ndarray,
    heads: np.ndarray,
    half_edge_edge: np.ndarray,
    interior: np.ndarray,
    n_vertices: int,
) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Ordered boundary loops from the boundary half-edges (tail → head)."""
    bmask = ~interior[half_edge_edge]
    bt = tails[bmask]
    bh = heads[bmask]
    vertex_loop = np.full(n_vertices, -1, dtype=np.int64)
    if bt.size == 0:
        return (), vertex_loop
    nxt = np.full(n_vertices, -1, dtype=np.int64)
    if np.unique(bt).size != bt.size:
        dup = _first_duplicate(bt)
        raise InputError(f"non-manifold vertex {dup}: it lies on the boundary more than once")
    nxt[bt] = bh
    visited = np.zeros(n_vertices, dtype=bool)
    loops: list[np.ndarray] = []
    for start in np.sort(bt):
        if visited[start]:
            continue
        loop = [int(start)]
        visited[start] = True
        v = int(nxt[start])
        while v != start:
            if v < 0 or visited[v]:
                raise InputError(f"boundary through vertex {start} does not close into a loop")
            visited[v] = True
            loop.append(v)
            v = int(nxt[v])
        loops.append(np.asarray(loop, dtype=np.int64))
    for i, lp in enumerate(loops):
        vertex_loop[lp] = i
    return tuple(loops), vertex_loop


def _first_duplicate(values: np.ndarray) -> int:
    order = np.sort(values)
    return int(order[np.argmax(order[1:] == order[:-1])])
