"""Random keyframes for continuity studies (tests and ``benchmarks/continuity.py``).

Two kinds, as config ``design`` specs (so a run designs them like any config does):

* ``"smoothest"``: the smoothest N-RoSy with 1–3 random face constraints;
* ``"prescribed"``: singularities of index ``±1/N`` at random interior vertices at
  least ``min_hops`` edges apart (:func:`~polarinterp.testing.indices.separated_indices`):
  ``N|χ|`` of the sign of ``χ`` on a closed mesh (the index theorem), plus one
  ``+1/−1`` pair on a torus (``χ = 0``), and the cones the mesh forces at this ``N``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh
from polarinterp.testing.indices import separated_indices

__all__ = ["random_keyframe"]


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
        Drawn from (consecutive calls with one generator give different keyframes).
    min_hops : int
        Least edge distance between prescribed singularities.

    Returns
    -------
    dict
        ``{"design": {"method": "smoothest", "constraints": [...]}}`` or
        ``{"design": {"method": "prescribed", "singularities": [...]}}``.

    Raises
    ------
    InputError
        Unknown ``kind``, or no room on the mesh for the singularities.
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
    count = abs(total) + (2 if total == 0 else 0)
    try:
        sing = separated_indices(
            mesh, N, count, seed=int(rng.integers(2**32)), min_hops=min_hops
        )
    except ValueError as err:
        raise InputError(str(err)) from None
    return {
        "design": {
            "method": "prescribed",
            "singularities": [{"vertex": v, "index": i} for v, i in sorted(sing.items())],
        }
    }
