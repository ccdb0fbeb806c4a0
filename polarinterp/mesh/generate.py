"""Deterministic built-in meshes (one concept: the generated test surfaces).

Every generator returns ``(V, F)`` with ``V`` ``(nV, 3)`` float64 and ``F`` ``(nF, 3)``
int64; the result passes :func:`polarinterp.mesh.validate.validate_mesh` (manifold,
consistently oriented, one component, no degenerate or unreferenced element), faces are
CCW with outward normals (``+z`` for the flat ones), and the same arguments always give
the same arrays.

=========================  =====  ======  ==========================================
generator                  genus  loops   notes
=========================  =====  ======  ==========================================
:func:`icosphere`          0      0       subdivided icosahedron, projected to sphere
:func:`torus`              1      0       ``nu x nv`` grid on a torus of revolution
:func:`disk`               0      1       flat, centre vertex 0, rings of ``6k`` verts
:func:`annulus`            0      2       flat, ``rings + 1`` circles of ``segments``
:func:`genus_surface`      g      0       smoothed slab with ``g`` square holes
=========================  =====  ======  ==========================================

:func:`builtin_mesh` parses specs such as ``"icosphere:3"`` or ``"genus2"``;
:func:`subdivide` does midpoint 1-to-4 subdivision (used to build large benchmark meshes).
"""

from __future__ import annotations

import re

import numpy as np
import scipy.sparse as sp

from polarinterp.errors import InputError

__all__ = [
    "BUILTIN_CHOICES",
    "annulus",
    "builtin_mesh",
    "disk",
    "genus_surface",
    "icosphere",
    "subdivide",
    "torus",
]

BUILTIN_CHOICES: tuple[str, ...] = (
    "icosphere[:SUBDIVISIONS]",
    "torus[:NU]",
    "disk[:RINGS]",
    "annulus[:RINGS]",
    "genus2[:RESOLUTION]",
    "genus3[:RESOLUTION]",
    "genusG[:RESOLUTION] (any G >= 2)",
)


def subdivide(
    V: np.ndarray, F: np.ndarray, levels: int = 1, *, sphere_radius: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint (1-to-4) subdivision.

    Each triangle ``(a, b, c)`` becomes ``(a, ab, ca), (ab, b, bc), (ca, bc, c),
    (ab, bc, ca)`` where ``ab`` is the midpoint of edge ``ab``; orientation is preserved,
    the original vertices keep their indices and the new ones follow in the order of the
    sorted unique edges. The shape of planar meshes is preserved exactly.

    Parameters
    ----------
    V : numpy.ndarray
        ``(nV, 3)`` vertex positions.
    F : numpy.ndarray
        ``(nF, 3)`` triangles.
    levels : int, default 1
        Number of subdivision rounds (faces are multiplied by ``4**levels``).
    sphere_radius : float, optional
        If given, every vertex is projected radially (about the origin) onto the sphere of
        this radius after each round.

    Returns
    -------
    V : numpy.ndarray
        ``(nV', 3)`` float64.
    F : numpy.ndarray
        ``(4**levels * nF, 3)`` int64.
    """
    if levels < 0:
        raise InputError(f"subdivide: levels must be >= 0, got {levels}")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    for _ in range(levels):
        nV = V.shape[0]
        he = np.stack([F, F[:, [1, 2, 0]]], axis=2).reshape(-1, 2)  # (3 nF, 2): ab, bc, ca
        key = np.minimum(he[:, 0], he[:, 1]) * nV + np.maximum(he[:, 0], he[:, 1])
        uniq, inv = np.unique(key, return_inverse=True)
        a, b = np.divmod(uniq, nV)
        mids = 0.5 * (V[a] + V[b])
        m = (inv.reshape(-1, 3) + nV).astype(np.int64)  # columns: ab, bc, ca
        ab, bc, ca = m[:, 0], m[:, 1], m[:, 2]
        x, y, z = F[:, 0], F[:, 1], F[:, 2]
        F = np.concatenate(
            [
                np.stack([x, ab, ca], axis=1),
                np.stack([ab, y, bc], axis=1),
                np.stack([ca, bc, z], axis=1),
                np.stack([ab, bc, ca], axis=1),
            ]
        )
        V = np.concatenate([V, mids])
        if sphere_radius is not None:
            V = V * (sphere_radius / np.linalg.norm(V, axis=1))[:, None]
    return np.ascontiguousarray(V), np.ascontiguousarray(F)


def icosphere(subdivisions: int = 2, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Icosahedron subdivided ``subdivisions`` times, vertices on the sphere.

    Parameters
    ----------
    subdivisions : int, default 2
        Rounds of 1-to-4 subdivision: ``20 * 4**subdivisions`` faces.
    radius : float, default 1.0
        Sphere radius (centred at the origin).

    Returns
    -------
    V : numpy.ndarray
        ``(10 * 4**s + 2, 3)`` float64.
    F : numpy.ndarray
        ``(20 * 4**s, 3)`` int64, outward normals.
    """
    if subdivisions < 0 or radius <= 0:
        raise InputError(
            f"icosphere: need subdivisions >= 0 and radius > 0, got {subdivisions}, {radius}"
        )
    p = (1.0 + 5.0**0.5) / 2.0
    V = np.array(
        [
            [-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0],
            [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
            [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1],
        ],
        dtype=np.float64,
    )  # fmt: skip
    F = np.array(
        [
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
            [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
            [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
            [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ],
        dtype=np.int64,
    )  # fmt: skip
    V = V * (radius / np.linalg.norm(V, axis=1))[:, None]
    return subdivide(V, F, subdivisions, sphere_radius=radius)


def torus(
    R: float = 1.0, r: float = 0.4, nu: int = 48, nv: int = 24
) -> tuple[np.ndarray, np.ndarray]:
    """Torus of revolution about ``z`` (genus 1).

    Vertex ``i * nv + j`` is at ``((R + r cos v_j) cos u_i, (R + r cos v_j) sin u_i,
    r sin v_j)`` with ``u_i = 2 pi i / nu`` and ``v_j = 2 pi j / nv``; each grid quad is
    split into two triangles.

    Parameters
    ----------
    R, r : float
        Major and minor radius, ``R > r > 0``.
    nu, nv : int
        Segments around the axis and around the tube (both ``>= 3``).

    Returns
    -------
    V : numpy.ndarray
        ``(nu * nv, 3)`` float64.
    F : numpy.ndarray
        ``(2 * nu * nv, 3)`` int64, outward normals.
    """
    if not (R > r > 0) or nu < 3 or nv < 3:
        raise InputError(f"torus: need R > r > 0 and nu, nv >= 3, got {R}, {r}, {nu}, {nv}")
    u = 2.0 * np.pi * np.arange(nu) / nu
    v = 2.0 * np.pi * np.arange(nv) / nv
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rho = R + r * np.cos(vv)
    V = np.stack([rho * np.cos(uu), rho * np.sin(uu), r * np.sin(vv)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    i1, j1 = (i + 1) % nu, (j + 1) % nv
    p00, p10, p11, p01 = i * nv + j, i1 * nv + j, i1 * nv + j1, i * nv + j1
    F = np.concatenate(
        [np.stack([p00, p10, p11], -1).reshape(-1, 3), np.stack([p00, p11, p01], -1).reshape(-1, 3)]
    )
    return V, F.astype(np.int64)


def _strip(
    inner: np.ndarray, a_in: np.ndarray, outer: np.ndarray, a_out: np.ndarray
) -> list[tuple[int, int, int]]:
    """Triangulate between two closed CCW vertex loops by merging their angles."""
    n0, n1 = inner.size, outer.size
    tris: list[tuple[int, int, int]] = []
    i = j = 0
    while i < n0 or j < n1:
        next_in = a_in[(i + 1) % n0] + 2.0 * np.pi * ((i + 1) // n0)
        next_out = a_out[(j + 1) % n1] + 2.0 * np.pi * ((j + 1) // n1)
        if j < n1 and (i >= n0 or next_out < next_in - 1e-9):
            tris.append((int(inner[i % n0]), int(outer[j % n1]), int(outer[(j + 1) % n1])))
            j += 1
        else:
            tris.append((int(inner[i % n0]), int(outer[j % n1]), int(inner[(i + 1) % n0])))
            i += 1
    return tris


def disk(rings: int = 10, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Flat hexagon-like disk in the plane ``z = 0``.

    Vertex 0 is the centre; ring ``k = 1..rings`` has ``6 k`` vertices at radius
    ``k / rings * radius`` (angles ``2 pi j / (6 k)``), so triangles are close to
    equilateral. One boundary loop (the outer ring).

    Parameters
    ----------
    rings : int, default 10
        Number of rings (``>= 1``).
    radius : float, default 1.0
        Outer radius.

    Returns
    -------
    V : numpy.ndarray
        ``(1 + 3 rings (rings + 1), 3)`` float64.
    F : numpy.ndarray
        ``(6 rings**2, 3)`` int64, normals ``+z``.
    """
    if rings < 1 or radius <= 0:
        raise InputError(f"disk: need rings >= 1 and radius > 0, got {rings}, {radius}")
    pts = [np.zeros((1, 3))]
    idx = [np.array([0])]
    ang = [np.array([0.0])]
    start = 1
    tris: list[tuple[int, int, int]] = []
    for k in range(1, rings + 1):
        n = 6 * k
        a = 2.0 * np.pi * np.arange(n) / n
        rad = radius * k / rings
        pts.append(np.stack([rad * np.cos(a), rad * np.sin(a), np.zeros(n)], axis=1))
        cur = np.arange(start, start + n)
        if k == 1:
            tris.extend((0, int(cur[j]), int(cur[(j + 1) % n])) for j in range(n))
        else:
            tris.extend(_strip(idx[-1], ang[-1], cur, a))
        idx.append(cur)
        ang.append(a)
        start += n
    return np.concatenate(pts), np.array(tris, dtype=np.int64)


def annulus(
    r_in: float = 0.4, r_out: float = 1.0, rings: int = 8, segments: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """Flat annulus in ``z = 0`` with two boundary loops.

    ``rings + 1`` circles of ``segments`` vertices each, radii evenly spaced from ``r_in``
    to ``r_out``; odd circles are rotated by half a segment. Vertex ``k * segments + j``
    is vertex ``j`` of circle ``k`` (circle 0 is the inner boundary).

    Parameters
    ----------
    r_in, r_out : float
        Inner and outer radius, ``0 < r_in < r_out``.
    rings : int, default 8
        Number of bands between the circles (``>= 1``).
    segments : int, default 64
        Vertices per circle (``>= 3``).

    Returns
    -------
    V : numpy.ndarray
        ``((rings + 1) * segments, 3)`` float64.
    F : numpy.ndarray
        ``(2 * rings * segments, 3)`` int64, normals ``+z``.
    """
    if not (0 < r_in < r_out) or rings < 1 or segments < 3:
        raise InputError(
            f"annulus: need 0 < r_in < r_out, rings >= 1, segments >= 3, "
            f"got {r_in}, {r_out}, {rings}, {segments}"
        )
    pts = []
    tris: list[tuple[int, int, int]] = []
    prev_idx = prev_ang = None
    for k in range(rings + 1):
        a = 2.0 * np.pi * (np.arange(segments) + 0.5 * (k % 2)) / segments
        rad = r_in + (r_out - r_in) * k / rings
        pts.append(np.stack([rad * np.cos(a), rad * np.sin(a), np.zeros(segments)], axis=1))
        cur = np.arange(k * segments, (k + 1) * segments)
        if prev_idx is not None and prev_ang is not None:
            tris.extend(_strip(prev_idx, prev_ang, cur, a))
        prev_idx, prev_ang = cur, a
    return np.concatenate(pts), np.array(tris, dtype=np.int64)


def _voxel_surface(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward-oriented boundary quads (split into triangles) of a boolean voxel grid."""
    occ = np.pad(occ, 1)
    _, ny, nz = occ.shape
    sy, sz = ny + 1, nz + 1

    def vid(i: np.ndarray, j: np.ndarray, k: np.ndarray) -> np.ndarray:
        return (i * sy + j) * sz + k

    quads = []
    # x faces: plane x = i between cells i-1 and i
    d = occ[1:, :, :].astype(np.int8) - occ[:-1, :, :].astype(np.int8)  # +1: empty -> full
    for sign in (-1, 1):  # -1: cell i-1 full, cell i empty => normal +x
        i, j, k = np.nonzero(d == sign)
        i = i + 1
        q = np.stack([vid(i, j, k), vid(i, j + 1, k), vid(i, j + 1, k + 1), vid(i, j, k + 1)], 1)
        quads.append(q if sign == -1 else q[:, ::-1])
    d = occ[:, 1:, :].astype(np.int8) - occ[:, :-1, :].astype(np.int8)
    for sign in (-1, 1):  # normal +y for sign -1
        i, j, k = np.nonzero(d == sign)
        j = j + 1
        q = np.stack([vid(i, j, k), vid(i, j, k + 1), vid(i + 1, j, k + 1), vid(i + 1, j, k)], 1)
        quads.append(q if sign == -1 else q[:, ::-1])
    d = occ[:, :, 1:].astype(np.int8) - occ[:, :, :-1].astype(np.int8)
    for sign in (-1, 1):  # normal +z for sign -1
        i, j, k = np.nonzero(d == sign)
        k = k + 1
        q = np.stack([vid(i, j, k), vid(i + 1, j, k), vid(i + 1, j + 1, k), vid(i, j + 1, k)], 1)
        quads.append(q if sign == -1 else q[:, ::-1])
    Q = np.concatenate(quads)
    used, Qc = np.unique(Q, return_inverse=True)
    Qc = Qc.reshape(-1, 4)
    k = used % sz
    j = (used // sz) % sy
    i = used // (sz * sy)
    V = np.stack([i, j, k], axis=1).astype(np.float64)
    F = np.concatenate([Qc[:, [0, 1, 2]], Qc[:, [0, 2, 3]]]).astype(np.int64)
    return V, F


def _taubin(
    V: np.ndarray, F: np.ndarray, iterations: int, lam: float = 0.5, mu: float = -0.53
) -> np.ndarray:
    """Taubin lambda/mu smoothing with the uniform Laplacian (shrinkage-free)."""
    n = V.shape[0]
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    A = sp.coo_matrix((np.ones(E.shape[0]), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    deg = np.asarray(A.sum(axis=1)).ravel()
    W = sp.diags(1.0 / deg) @ A
    for _ in range(iterations):
        V = V + lam * (W @ V - V)
        V = V + mu * (W @ V - V)
    return V


def genus_surface(g: int, resolution: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Closed surface of genus ``g``: a smoothed slab with ``g`` square holes.

    The solid is the box ``[0, 2g+1] x [0, 3] x [0, 1]`` minus the unit squares
    ``[2k+1, 2k+2] x [1, 2]`` (``k < g``) extruded through it, voxelised at
    ``resolution`` cells per unit; its boundary is triangulated and lightly Taubin-smoothed
    (10 rounds, uniform weights). Smoothing moves vertices off the lattice and softens
    the corners, but the slab's edges stay fairly sharp creases (dihedral angles up to
    about 90 degrees), so curvature concentrates there. The result is scaled to fit in
    ``[-1, 1]`` along ``x`` and centred at the origin.

    Parameters
    ----------
    g : int
        Genus, ``>= 1`` (``g = 1`` gives a square "torus"; prefer :func:`torus`).
    resolution : int, default 4
        Voxels per unit length (``>= 2``); ``g = 3`` has about 2.3k faces at 4.

    Returns
    -------
    V : numpy.ndarray
        ``(nV, 3)`` float64.
    F : numpy.ndarray
        ``(nF, 3)`` int64 with ``nV - nF / 2 = 2 - 2 g``, outward normals.
    """
    if g < 1 or resolution < 2:
        raise InputError(f"genus_surface: need g >= 1 and resolution >= 2, got {g}, {resolution}")
    s = resolution
    occ = np.ones(((2 * g + 1) * s, 3 * s, s), dtype=bool)
    for k in range(g):
        occ[(2 * k + 1) * s : (2 * k + 2) * s, s : 2 * s, :] = False
    V, F = _voxel_surface(occ)
    V = _taubin(V, F, iterations=10)
    V = V - 0.5 * (V.max(axis=0) + V.min(axis=0))
    V = V / (0.5 * (V[:, 0].max() - V[:, 0].min()))
    return np.ascontiguousarray(V), F


_SPEC = re.compile(r"^\s*([a-z]+?)([0-9]*)\s*(?::\s*([0-9]+))?\s*$")


#: Most faces a built-in mesh may have (checked before it is built: ``torus:100000`` would
#: ask for ten billion faces). 2²⁴ ≈ 16.8M, sixteen times the 1M-face torus of
#: ``configs/large.yaml``; larger meshes come from files.
MAX_BUILTIN_FACES = 1 << 24


def builtin_faces(name: str, genus: int | None, param: int | None) -> int | None:
    """The face count of a built-in mesh spelling, without building it (``None``: an
    unknown name, left to :func:`builtin_mesh`'s message)."""
    if name == "genus" and genus is not None:
        res = param if param is not None else 4
        return (36 * genus + 28) * res * res
    if name == "icosphere":
        return 20 * 4 ** min(param if param is not None else 2, 64)
    if name == "torus":
        nu = param if param is not None else 48
        return 2 * nu * max(3, nu // 2)
    if name == "disk":
        return 6 * (param if param is not None else 10) ** 2
    if name == "annulus":
        return 128 * (param if param is not None else 8)
    return None


def builtin_mesh(spec: str) -> tuple[np.ndarray, np.ndarray]:
    """Built-in mesh from a short spec.

    Parameters
    ----------
    spec : str
        ``"icosphere[:SUBDIVISIONS]"``, ``"torus[:NU]"`` (``nv = NU // 2``),
        ``"disk[:RINGS]"``, ``"annulus[:RINGS]"`` or ``"genusG[:RESOLUTION]"`` with
        ``G >= 2`` (e.g. ``"genus2"``, ``"genus3:6"``). Case-insensitive.

    Returns
    -------
    V : numpy.ndarray
        ``(nV, 3)`` float64.
    F : numpy.ndarray
        ``(nF, 3)`` int64.

    Raises
    ------
    InputError
        For an unknown name or a bad parameter; the message lists the choices.
    """
    choices = "Choose one of: " + ", ".join(BUILTIN_CHOICES)
    m = _SPEC.match(spec.lower())
    if m is None:
        raise InputError(f"unknown built-in mesh {spec!r}. {choices}")
    name, num, param = m.group(1), m.group(2), m.group(3)
    arg = int(param) if param is not None else None
    faces = builtin_faces(name, int(num) if num else None, arg)
    if faces is not None and faces > MAX_BUILTIN_FACES:
        raise InputError(
            f"built-in mesh {spec!r} would have {faces:,} faces; built-in meshes have at most "
            f"{MAX_BUILTIN_FACES:,} (give a smaller parameter, or a mesh file)"
        )
    if name == "genus" and num:
        g = int(num)
        if g < 2:
            raise InputError(f"built-in mesh {spec!r}: genus must be >= 2 (use torus). {choices}")
        return genus_surface(g, resolution=arg if arg is not None else 4)
    if num:
        raise InputError(f"unknown built-in mesh {spec!r}. {choices}")
    if name == "icosphere":
        return icosphere(arg if arg is not None else 2)
    if name == "torus":
        nu = arg if arg is not None else 48
        return torus(nu=nu, nv=max(3, nu // 2))
    if name == "disk":
        return disk(arg if arg is not None else 10)
    if name == "annulus":
        return annulus(rings=arg if arg is not None else 8)
    raise InputError(f"unknown built-in mesh {spec!r}. {choices}")
