"""Per-face and per-edge geometry: areas, bases, angles, cotan weights, transport.

Units: lengths in mesh units, areas in mesh units², angles in radians.
Tangent vectors of face ``f`` are complex numbers in the basis
``B1 = normalize(x1 − x0)``, ``B2 = n × B1`` (``docs/conventions.md``).
"""

from __future__ import annotations

import numpy as np

from polarinterp.mesh.topology import Topology

TWO_PI = 2.0 * np.pi


def wrap_angle(x: np.ndarray | float, period: float = TWO_PI) -> np.ndarray:
    """Wrap angles into ``(−period/2, period/2]``.

    Parameters
    ----------
    x : array_like
        Angles in radians.
    period : float
        ``2π`` for principal values, ``2π/N`` for N-RoSy matchings.
    """
    x = np.asarray(x, dtype=float)
    half = 0.5 * period
    if x.ndim == 0:
        return half - np.mod(half - x, period)
    y = half - x
    wrap_in_place(y, period)
    np.subtract(half, y, out=y)
    return y


def wrap_in_place(y: np.ndarray, period: float) -> None:
    """``y ← np.mod(y, period)`` for ``period > 0``, bit for bit where it matters.

    ``np.mod`` (floor modulo through ``fmod``) is ~20 ns per element; where
    ``0 ≤ y < period`` it returns ``y`` itself (up to the sign of a zero), so only the
    other elements go through it — usually few: the angles of a field differ little
    across an edge. ``half − y`` afterwards is bit-identical to
    ``half − np.mod(y, period)`` (a zero's sign does not survive the subtraction).

    Parameters
    ----------
    y : ndarray of float
        Changed in place.
    period : float
        Positive.
    """
    out = (y < 0.0) | (y >= period)
    # np.mod of the few that are outside (or of all, when most are: no gather)
    if np.count_nonzero(out) > y.size // 2:
        np.mod(y, period, out=y)
    elif out.any():
        y[out] = np.mod(y[out], period)


def face_normals_areas(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals ``(|F|, 3)`` and face areas ``(|F|,)``."""
    x0, x1, x2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cr = np.cross(x1 - x0, x2 - x0)
    dbl = np.linalg.norm(cr, axis=1)
    return cr / dbl[:, None], 0.5 * dbl


def face_bases(V: np.ndarray, F: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent bases ``B1, B2`` of shape ``(|F|, 3)`` each."""
    b1 = V[F[:, 1]] - V[F[:, 0]]
    b1 /= np.linalg.norm(b1, axis=1)[:, None]
    b2 = np.cross(normals, b1)
    return b1, b2


def corner_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Interior angle ``(|F|, 3)`` of face ``f`` at its ``k``-th corner ``F[f, k]``."""
    out = np.empty(F.shape, dtype=float)
    for k in range(3):
        p = V[F[:, k]]
        u = V[F[:, (k + 1) % 3]] - p
        w = V[F[:, (k + 2) % 3]] - p
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
    return out


def cotan_weights(topo: Topology, angles: np.ndarray) -> np.ndarray:
    """``½(cot α + cot β)`` per edge ``(|E|,)``; boundary edges get one term only.

    The angle opposite half-edge ``F[f,k] → F[f,k+1]`` is the corner ``k+2``.
    """
    w = np.zeros(topo.n_edges)
    opp = angles[:, [2, 0, 1]]
    np.add.at(w, topo.face_edges.reshape(-1), 0.5 / np.tan(opp.reshape(-1)))
    return w


def angle_defects(topo: Topology, F: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Angle defect ``K̄_v`` ``(|V|,)``: ``2π − Σα`` inside, ``π − Σα`` on the boundary."""
    total = np.bincount(F.reshape(-1), weights=angles.reshape(-1), minlength=topo.n_vertices)
    base = np.where(topo.boundary_vertex_mask, np.pi, TWO_PI)
    return base - total


def edge_in_face(
    V: np.ndarray, topo: Topology, b1: np.ndarray, b2: np.ndarray, faces: np.ndarray
) -> np.ndarray:
    """Edge vector ``x_b − x_a`` of every edge expressed in the complex basis of ``faces``.

    Parameters
    ----------
    faces : (|E|,) int
        One face per edge (``-1`` entries give ``nan``).
    """
    ev = V[topo.edges[:, 1]] - V[topo.edges[:, 0]]
    out = np.full(topo.n_edges, np.nan + 0j)
    ok = faces >= 0
    f = faces[ok]
    out[ok] = np.einsum("ij,ij->i", ev[ok], b1[f]) + 1j * np.einsum("ij,ij->i", ev[ok], b2[f])
    return out


def levi_civita_transport(
    V: np.ndarray, topo: Topology, b1: np.ndarray, b2: np.ndarray
) -> np.ndarray:
    """Discrete Levi-Civita transport angle ``ρ_e = arg(ê_R) − arg(ê_L)`` (principal value).

    A tangent vector with angle ``φ`` in ``L(e)``'s basis has angle ``φ + ρ_e`` in
    ``R(e)``'s basis after transport across ``e``. Zero on boundary edges.

    Returns
    -------
    (|E|,) float
    """
    rho = np.zeros(topo.n_edges)
    it = topo.interior
    eL = edge_in_face(V, topo, b1, b2, topo.edge_faces[:, 0])
    eR = edge_in_face(V, topo, b1, b2, topo.edge_faces[:, 1])
    rho[it] = np.angle(eR[it] * np.conj(eL[it]))
    return rho
