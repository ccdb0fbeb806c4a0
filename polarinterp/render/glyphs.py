"""Glyphs of an N-RoSy: which faces carry one, and the segments that draw it.

Each chosen face gets its N directions as N segments from the face centroid (a cross
for N = 4, a line through the centroid for N = 2), lifted a little along the face
normal so the surface does not hide them. N = 1 is drawn as an arrow centred on the
face. Segments are thin flat ribbons lying on the face (:func:`glyph_mesh`): plain
triangles, which software rasterisers (Mesa's llvmpipe under EGL) draw far faster than
polyscope's cylinder impostors.

On big meshes the glyphs are sub-sampled to a readable density: a greedy Poisson-disk
selection of face centroids (visited in a fixed pseudo-random order, seed 0: the same
faces on every run) keeps faces at least ``spacing`` apart. ``density`` chooses
``spacing`` from the picture: :data:`GLYPH_PIXELS` pixels at the camera's target
distance, or the mesh's own face spacing when that is larger (then every face has a
glyph). ``--glyphs K`` asks for at most ``K`` glyphs (the spacing is searched so the
count is just under ``K``); ``all`` draws every face.

The selection is fixed for a whole run (every frame draws the same faces), so frames
differ only where the field does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from polarinterp.errors import InputError

__all__ = [
    "GLYPH_PIXELS",
    "GlyphLayout",
    "face_frames",
    "glyph_layout",
    "glyph_mesh",
    "parse_glyphs",
    "select_faces",
]

#: Target distance between neighbouring glyphs in pixels (``--glyphs density``).
GLYPH_PIXELS = 18.0
#: Half-length of a glyph as a fraction of the glyph spacing.
LENGTH_RATIO = 0.42


def parse_glyphs(spec: str) -> str | int:
    """``--glyphs`` value: ``"density"``, ``"all"`` or a count ``K >= 0``."""
    s = spec.strip().lower()
    if s in ("density", "all"):
        return s
    try:
        k = int(s)
    except ValueError:
        raise InputError(
            f"--glyphs: expected 'density', 'all' or a number of glyphs, got {spec!r}"
        ) from None
    if k < 0:
        raise InputError(f"--glyphs: the number of glyphs must be >= 0, got {k}")
    return k


def face_frames(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroids ``(|F|, 3)``, unit normals ``(|F|, 3)`` and areas ``(|F|,)``."""
    P = V[F]
    c = P.mean(axis=1)
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    a = np.linalg.norm(n, axis=1)
    return c, n / np.where(a > 0, a, 1.0)[:, None], a / 2


def select_faces(centroids: np.ndarray, spacing: float) -> np.ndarray:
    """Faces whose centroids are pairwise at least ``spacing`` apart (sorted ids).

    Greedy Poisson-disk sampling in a fixed pseudo-random order (seed 0): deterministic,
    roughly uniform, maximal (every face is within ``spacing`` of a chosen one).
    """
    from scipy.spatial import cKDTree

    n = len(centroids)
    if spacing <= 0 or n == 0:
        return np.arange(n)
    order = np.random.default_rng(0).permutation(n)
    tree = cKDTree(centroids)
    taken = np.zeros(n, dtype=bool)
    blocked = np.zeros(n, dtype=bool)
    for f in order:
        if blocked[f]:
            continue
        taken[f] = True
        blocked[tree.query_ball_point(centroids[f], r=spacing)] = True
    return np.flatnonzero(taken)


@dataclass(frozen=True)
class GlyphLayout:
    """The faces with a glyph and the glyphs' size.

    Attributes
    ----------
    faces : (k,) int64
        Faces that carry a glyph.
    half_length : float
        Length of each of the N segments (world units).
    radius : float
        Half-width of the segments (world units).
    lift : float
        Offset of the glyph's centre along the face normal.
    """

    faces: np.ndarray
    half_length: float
    radius: float
    lift: float


def glyph_layout(
    V: np.ndarray,
    F: np.ndarray,
    mode: str | int,
    pixel: float,
    mean_edge: float,
) -> GlyphLayout:
    """Choose glyph faces and sizes.

    Parameters
    ----------
    V, F : arrays
        The mesh.
    mode : "density", "all" or int
        See :func:`parse_glyphs`.
    pixel : float
        World length of one pixel at the camera's target distance.
    mean_edge : float
        Mean edge length of the mesh.

    Returns
    -------
    GlyphLayout
    """
    c, _, _ = face_frames(V, F)
    face_gap = mean_edge / math.sqrt(3)  # ~ distance between neighbouring centroids
    if mode == "all":
        faces = np.arange(len(F))
        spacing = face_gap
    elif mode == "density":
        spacing = GLYPH_PIXELS * pixel
        if spacing <= 1.25 * face_gap:
            faces, spacing = np.arange(len(F)), face_gap
        else:
            faces = select_faces(c, spacing)
    else:
        k = int(mode)
        if k == 0:
            faces, spacing = np.zeros(0, dtype=np.int64), face_gap
        elif k >= len(F):
            faces, spacing = np.arange(len(F)), face_gap
        else:
            faces, spacing = _select_count(c, k, face_gap)
    half = LENGTH_RATIO * spacing
    radius = max(0.06 * half, 0.6 * pixel)
    return GlyphLayout(np.asarray(faces, dtype=np.int64), float(half), radius, 1.2 * radius)


def _select_count(c: np.ndarray, k: int, face_gap: float) -> tuple[np.ndarray, float]:
    """Poisson-disk selection with at most ``k`` faces (bisection on the spacing)."""
    # k disks of radius s/2 cover about the faces' area: start the bracket there
    P = c - c.mean(axis=0)
    extent = float(np.sqrt(np.sum(np.var(P, axis=0)))) or 1.0
    lo, hi = face_gap, 4.0 * extent
    best, best_s = select_faces(c, hi), hi
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        sel = select_faces(c, mid)
        if len(sel) <= k:
            best, best_s, hi = sel, mid, mid
        else:
            lo = mid
        if hi / lo < 1.02:
            break
    return best, best_s


def _quads(a: np.ndarray, b: np.ndarray, side: np.ndarray, base: int) -> tuple[list, list]:
    """Ribbons from ``a`` to ``b`` (k, 3), half-width vectors ``side`` (k, 3)."""
    k = len(a)
    verts = [a - side, a + side, b + side, b - side]
    i = base + np.arange(k)
    tris = [np.c_[i, i + k, i + 2 * k], np.c_[i, i + 2 * k, i + 3 * k]]
    return verts, tris


def glyph_mesh(
    N: int,
    centroids: np.ndarray,
    normals: np.ndarray,
    vectors: np.ndarray,
    layout: GlyphLayout,
    visible: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of the glyphs of one frame: flat ribbons lying on their faces.

    Each of the N directions of a face is a ribbon of width ``2 · layout.radius`` from
    the centroid (lifted by ``layout.lift`` along the normal) to ``layout.half_length``
    away; N = 1 is an arrow centred on the face: a shaft and a triangular head. Ribbons
    are plain triangles (no geometry shader), so a frame of thousands of glyphs draws
    as fast as the surface.

    Parameters
    ----------
    N : int
    centroids, normals : (k, 3)
        Of the glyph faces.
    vectors : (k, 3)
        Representative vectors of the glyph faces (projected to the face, normalised).
    layout : GlyphLayout
    visible : (k,) bool, optional
        Faces to draw (e.g. non-zero magnitude); the others get no glyph.

    Returns
    -------
    V : (m, 3) float
    F : (t, 3) int64
        ``8`` triangles per face for N = 4 (two per ribbon); the vertex count per face is
        fixed for a given N, so frames of one layout share ``F``.
    """
    if visible is not None:
        keep = np.flatnonzero(visible)
        centroids, normals, vectors = centroids[keep], normals[keep], vectors[keep]
    L, hw = layout.half_length, layout.radius
    base = centroids + layout.lift * normals
    u = vectors - np.einsum("ij,ij->i", vectors, normals)[:, None] * normals
    nu = np.linalg.norm(u, axis=1)
    u = u / np.where(nu > 0, nu, 1.0)[:, None]
    w = np.cross(normals, u)
    verts: list[np.ndarray] = []
    tris: list[np.ndarray] = []
    count = 0
    if N == 1:
        head = 0.7 * L  # of the arrow's length 2L
        tail, neck, tip = base - L * u, base + (L - head) * u, base + L * u
        v, t = _quads(tail, neck, hw * w, 0)
        verts += v
        tris += t
        count = 4 * len(base)
        k = len(base)
        i = count + np.arange(k)
        verts += [tip, neck + 0.4 * head * w, neck - 0.4 * head * w]
        tris.append(np.c_[i, i + k, i + 2 * k])
    else:
        for j in range(N):
            a = 2 * math.pi * j / N
            d = math.cos(a) * u + math.sin(a) * w
            side = np.cross(normals, d) * hw
            v, t = _quads(base, base + L * d, side, count)
            verts += v
            tris += t
            count += 4 * len(base)
    if not len(base):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(verts), np.concatenate(tris).astype(np.int64)
