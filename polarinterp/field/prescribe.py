"""Checking prescribed indices against a mesh, before anything is solved.

:func:`check_prescribed` is the one place where a design's singularities, boundary-loop
and generator indices are checked: ids in range (as Python integers, so a huge id is
"out of range", never an overflow), singular vertices interior, numerators within
:mod:`polarinterp.limits` (a singularity's nonzero), and the index theorem
:math:`\\sum I_v + \\sum I_b = N\\chi` when every loop's index is given.
:func:`~polarinterp.field.design.design_from_indices` calls it first, and
``polarinterp validate`` calls it on a config's ``design`` keyframes, so both refuse the
same inputs with the same message.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from polarinterp.errors import InputError, TopologyError
from polarinterp.limits import check_element_id, check_index_numerator, is_integer

__all__ = ["check_prescribed"]


def _vertex_numerators(mesh, singularities: Mapping[int, int]) -> np.ndarray:
    Iv = np.zeros(mesh.n_vertices, dtype=np.int64)
    bmask = mesh.topology.boundary_vertex_mask
    for v, idx in singularities.items():
        v = check_element_id(v, mesh.n_vertices, "singularity vertex", "vertices")
        if bmask[v]:
            raise InputError(
                f"singularity vertex {v} lies on boundary loop "
                f"{int(mesh.topology.vertex_loop[v])}; "
                "boundary curvature is set per loop (boundary_indices in a config, "
                "--boundary LOOP:INDEX on the command line)"
            )
        Iv[v] += check_index_numerator(idx, f"singularity at vertex {v}", singularity=True)
    return Iv


def _as_mapping(
    values: Mapping[int, int] | Sequence[int] | None, n: int, what: str
) -> dict[int, int]:
    if values is None:
        return {}
    items = values.items() if isinstance(values, Mapping) else enumerate(values)
    out: dict[int, int] = {}
    for k, v in items:
        if not is_integer(k) or not 0 <= int(k) < n:
            raise InputError(f"{what} {k} does not exist (the mesh has {n})")
        out[int(k)] = check_index_numerator(v, f"{what} {int(k)}")
    return out


def check_prescribed(
    mesh,
    N: int,
    singularities: Mapping[int, int],
    boundary: Mapping[int, int] | Sequence[int] | None = None,
    generators: Mapping[int, int] | Sequence[int] | None = None,
) -> tuple[np.ndarray, dict[int, int], dict[int, int]]:
    """Check prescribed indices against ``mesh``.

    Parameters
    ----------
    mesh : TriMesh
    N : int
        Symmetry order (already checked).
    singularities : {vertex: I}
    boundary, generators : {id: I} or sequence, optional

    Returns
    -------
    Iv : (|V|,) int64
        Vertex numerators.
    given_b, given_g : dict of int to int
        The boundary-loop and generator numerators given.

    Raises
    ------
    InputError
        An id out of range, a singular vertex on the boundary, a bad numerator.
    TopologyError
        Every loop given and the sum is not ``N χ``.
    """
    if not isinstance(singularities, Mapping):
        raise InputError(
            "singularities must be a mapping {vertex: index numerator} (e.g. {12: 1, 40: -1}; "
            f"{{}} for none), got {type(singularities).__name__}"
        )
    Iv = _vertex_numerators(mesh, singularities)
    nb = mesh.n_boundary_loops
    given_b = _as_mapping(boundary, nb, "boundary loop")
    given_g = _as_mapping(generators, 2 * mesh.genus, "generator")
    required = N * mesh.chi
    if nb == 0 or len(given_b) == nb:
        total = int(Iv.sum()) + sum(given_b.values())
        if total != required:
            raise TopologyError(
                f"indices violate the index theorem: they sum to {total}, but must sum to "
                f"N·χ = {N}·{mesh.chi} = {required}"
                + (" (vertices and boundary loops)" if nb else "")
            )
    return Iv, given_b, given_g
