"""Singularities' trajectories over a whole run, as polylines.

``singularities.json`` lists the singular vertices of every frame, not who is who, so
trajectories are linked frame to frame: between frames ``k`` and ``k + 1`` the
singularities of each index value are paired by a minimum-total-distance assignment
(Hungarian, :func:`scipy.optimize.linear_sum_assignment`) and a pair is linked when
its vertices are at most ``max_jump`` apart. A singularity that stays on its vertex is
a trajectory of one point; a pair created or annihilated, a split or a merge (which
change the index) starts or ends a trajectory. The polylines join vertex positions, so
on a coarse mesh they follow the vertices the splatter moved the index through.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

__all__ = ["Trajectory", "link_trajectories", "trajectory_network"]


@dataclass(frozen=True)
class Trajectory:
    """One singularity followed over consecutive frames.

    Attributes
    ----------
    index : Fraction
        ``I/N``.
    frames : tuple of int
    vertices : tuple of int
        The singular vertex in each of ``frames``.
    """

    index: Fraction
    frames: tuple[int, ...]
    vertices: tuple[int, ...]


def link_trajectories(
    frames: list[dict[int, int]], V: np.ndarray, N: int, max_jump: float
) -> list[Trajectory]:
    """Link the singular vertices of consecutive frames into trajectories.

    Parameters
    ----------
    frames : list of dict
        Per frame ``{vertex: I}`` (integer numerators, non-zero).
    V : (|V|, 3) float
    N : int
    max_jump : float
        Largest distance between a singularity's vertices in two consecutive frames.

    Returns
    -------
    list of Trajectory
        Sorted by first frame, then first vertex.
    """
    from scipy.optimize import linear_sum_assignment

    open_: dict[tuple[int, int], list[tuple[int, int]]] = {}  # (frame, vertex) -> track
    tracks: list[list[tuple[int, int]]] = []
    for v in sorted(frames[0]) if frames else []:
        tracks.append([(0, v)])
        open_[(0, v)] = tracks[-1]
    for k in range(len(frames) - 1):
        a, b = frames[k], frames[k + 1]
        linked: set[int] = set()
        for I in sorted(set(a.values()) & set(b.values())):
            va = sorted(v for v, x in a.items() if x == I)
            vb = sorted(v for v, x in b.items() if x == I)
            D = np.linalg.norm(V[va][:, None, :] - V[vb][None, :, :], axis=2)
            rows, cols = linear_sum_assignment(D)
            for r, c in zip(rows, cols, strict=True):
                if D[r, c] <= max_jump:
                    t = open_.pop((k, va[r]))
                    t.append((k + 1, vb[c]))
                    open_[(k + 1, vb[c])] = t
                    linked.add(vb[c])
        for v in sorted(b):
            if v not in linked:
                tracks.append([(k + 1, v)])
                open_[(k + 1, v)] = tracks[-1]
        for key in [key for key in open_ if key[0] == k]:
            del open_[key]
    out = [
        Trajectory(
            Fraction(frames[t[0][0]][t[0][1]], N),
            tuple(f for f, _ in t),
            tuple(v for _, v in t),
        )
        for t in tracks
    ]
    return sorted(out, key=lambda t: (t.frames[0], t.vertices[0]))


def trajectory_network(
    trajectories: list[Trajectory], V: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[Fraction]]:
    """Nodes ``(m, 3)``, edges ``(e, 2)`` and each edge's index, for drawing.

    Consecutive points on the same vertex give no edge; trajectories of one point give
    none at all.
    """
    nodes: list[np.ndarray] = []
    edges: list[tuple[int, int]] = []
    idx: list[Fraction] = []
    base = 0
    for t in trajectories:
        verts = [t.vertices[0]] + [
            v for p, v in zip(t.vertices, t.vertices[1:], strict=False) if v != p
        ]
        if len(verts) < 2:
            continue
        nodes.append(V[verts])
        for j in range(len(verts) - 1):
            edges.append((base + j, base + j + 1))
            idx.append(t.index)
        base += len(verts)
    if not nodes:
        return np.zeros((0, 3)), np.zeros((0, 2), dtype=np.int64), []
    return np.concatenate(nodes), np.asarray(edges, dtype=np.int64), idx
