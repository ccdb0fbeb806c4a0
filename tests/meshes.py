"""Meshes the core test suite builds itself (no files needed)."""

from __future__ import annotations

from functools import cache

import numpy as np

from polarinterp.mesh import TriMesh
from polarinterp.mesh.generate import builtin_mesh

#: Generated meshes covering genus 0–3 and 0, 1, 2 boundary loops.
GENERATED = ("icosphere:3", "torus", "disk", "annulus", "genus2", "genus3")


@cache
def generated(spec: str) -> TriMesh:
    """A cached built-in mesh (operators are built once per test session)."""
    V, F = builtin_mesh(spec)
    return TriMesh(V, F, source=spec)


def polar_disk(
    rings: int = 8, segments: int = 48, radius: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Flat disk with a high-valence centre (vertex 0): rings of ``segments`` vertices.

    The centre has valence ``segments``, so a radial N-RoSy rotates by only
    ``2π/segments`` per edge around it and principal matching sees its index for any
    ``N < segments / 2``.
    """
    V = [np.zeros(3)]
    for r in range(1, rings + 1):
        rad = radius * r / rings
        off = 0.5 * (r % 2)
        a = 2 * np.pi * (np.arange(segments) + off) / segments
        V.extend(np.stack([rad * np.cos(a), rad * np.sin(a), np.zeros(segments)], axis=1))
    V = np.asarray(V)
    F = []
    ring = lambda r, k: 1 + (r - 1) * segments + (k % segments)  # noqa: E731
    for k in range(segments):
        F.append((0, ring(1, k), ring(1, k + 1)))
    for r in range(1, rings):
        for k in range(segments):
            a, b = ring(r, k), ring(r, k + 1)
            c, d = ring(r + 1, k), ring(r + 1, k + 1)
            if r % 2:  # outer ring shifted by +half a segment
                F.append((a, c, b))
                F.append((b, c, d))
            else:
                F.append((a, c, d))
                F.append((a, d, b))
    return V, np.asarray(F, dtype=np.int64)
