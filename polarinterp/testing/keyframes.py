"""Random keyframe pairs for continuity studies (tests and ``benchmarks/continuity.py``).

Two kinds, as config ``design`` specs (so a run designs them like any config does):

* ``"smoothest"``: the smoothest N-RoSy with 1–3 random face constraints;
* ``"prescribed"``: singularities of index ``±1/N`` at random interior vertices at
  least ``min_hops`` edges apart — ``N|χ|`` of the sign of ``χ`` (the index theorem),
  plus one ``+1/−1`` pair on a torus (``χ = 0``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh

__all__ = ["random_keyframe", "separated_vertices"]


def separated_vertices(
    mesh: TriMesh, count: int, min_hops: int, rng: np.random.Generator
) -> list[int]:
    """``count`` random interior vertices pairwise at least ``min_hops`` edges apart.

    Raises
    ------
    InputError
        The mesh has no room for that many (greedy random choice).
    """
    A = mesh.vertex_adjacency
    free = mesh.interior_vertices.copy()
    chosen: list[int] = []
    for v in rng.permutation(np.flatnonzero(free)):
        if len(chosen) == count:
            break
        if not free[v]:
            continue
        chosen.append(int(v))
        # block the ball of radius min_hops − 1 around v
        ball = {int(v)}
        frontier = [int(v)]
        for _ in range(max(min_hops - 1, 0)):
            nxt = []
            for u in frontier:
                for w in A.indices[A.indptr[u] : A.indptr[u + 1]]:
                    if int(w) not in ball:
                        ball.add(int(w))
                        nxt.append(int(w))
            frontier = nxt
        free[list(ball)] = False
    if len(chosen) < count:
        raise InputError(
            f"cannot place {count} vertices {min_hops} edges apart on {mesh.source}"
        )
    return chosen


def random_keyframe(
    mesh: TriMesh, N: int, kind: str, rng: np.random.Generator, *, min_hops: int = 5
) -> dict[str, Any]:
    """One random keyframe as a config keyframe entry ``{"design": {...}}``.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    kind : {"smoothest", "prescribed"}
    rng : numpy Generator
    min_hops : int
        Least edge distance between prescribed singularities.
    """
    if kind == "smoothest":
        k = int(rng.integers(1, 4))
        faces = rng.choice(mesh.n_faces, k, replace=False)
        return {
            "design": {
                "method": "smoothest",
                "constraints": [
                    {"face": int(f), "angle": float(rng.uniform(0.0, 2.0 * np.pi))}
                    for f in faces
                ],
            }
        }
    if kind != "prescribed":
        raise InputError(f"unknown keyframe kind {kind!r} (choose smoothest, prescribed)")
    total = N * mesh.chi
    pairs = 1 if total == 0 else 0
    n_neg = max(-total, 0) + pairs
    n_pos = max(total, 0) + pairs
    vs = separated_vertices(mesh, n_neg + n_pos, min_hops, rng)
    sing = [{"vertex": v, "index": -1} for v in vs[:n_neg]]
    sing += [{"vertex": v, "index": 1} for v in vs[n_neg:]]
    return {"design": {"method": "prescribed", "singularities": sing}}
