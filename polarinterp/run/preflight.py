"""Checks a run must pass once its mesh is built, before anything large is allocated.

:func:`preflight_run` is called by :func:`polarinterp.run.runner.run_config` right
after the mesh is built and by ``polarinterp validate`` (which builds the mesh too), so
``validate`` refuses what ``run`` would refuse before solving:

- the **polar** pipeline needs at least one interior vertex: its vertex potential
  :math:`ψ_v` (eq. 6) and the singularities it moves live on interior vertices; a mesh
  whose every vertex is on the boundary (one triangle, a strip) has no such unknowns and
  is refused with that reason (``pipeline: linear`` works on any mesh);
- the estimated peak memory (:mod:`polarinterp.run.memory`) must fit in the memory the
  machine has available.

:func:`preflight_config` is what ``validate`` runs after resolving: it builds the mesh
(which validates it), calls :func:`preflight_run`, reads every file keyframe against the
mesh (N, face count, values) and checks every design keyframe's ids and indices with the
same functions the designers use (:func:`polarinterp.field.prescribe.check_prescribed`,
and :func:`polarinterp.field.realisable.check_realisable`'s cut tests of indices no legal
field on the mesh can carry, which a design meets only after its solve); it solves
nothing.
"""

from __future__ import annotations

import itertools
from typing import Any

from polarinterp.errors import InputError
from polarinterp.run.memory import MemoryEstimate, check_run_memory

__all__ = ["check_interior", "preflight_config", "preflight_run"]


def preflight_run(
    mesh: Any, resolved: Any, *, frames: str = "streamed", block: int | None = None
) -> MemoryEstimate:
    """Refuse a run this mesh cannot support; return the memory estimate.

    Parameters
    ----------
    mesh : TriMesh
    resolved : ResolvedConfig
        Its ``pipeline``, ``frames`` and ``N`` are used.
    frames : {"streamed", "none", "memory"}
        Where the run's frames go (:mod:`polarinterp.run.streamed`): only ``memory``
        holds them all (``polarinterp run`` and ``validate`` stream).
    block : int, optional
        Frames per block.

    Raises
    ------
    InputError
        The polar pipeline on a mesh without interior vertices.
    ResourceError
        The estimated peak memory exceeds the available memory.
    """
    if resolved.pipeline == "polar":
        check_interior(mesh)
    keys = [k.frame_index for k in resolved.keyframes]
    polar = resolved.pipeline == "polar"
    segments = [b - a for a, b in itertools.pairwise(keys)] if polar else []
    return check_run_memory(
        mesh.n_vertices, mesh.n_faces, 2 * mesh.genus, resolved.frames, resolved.N,
        streamed=frames != "memory", block=block, segments=segments,
    )


def check_interior(mesh: Any) -> None:
    """Refuse, for the polar pipeline, a mesh without an interior vertex (a run's
    preflight and the Python API's :func:`~polarinterp.run.interpolate` alike).

    Raises
    ------
    InputError
        Every vertex is on the boundary.
    """
    if not bool(mesh.interior_vertices.any()):
        raise InputError(
            f"{mesh.source or 'mesh'}: every one of its {mesh.n_vertices} vertices is on the "
            "boundary; the polar pipeline needs at least one interior vertex (its vertex "
            "potential and singularities live there) — use a finer mesh, or pipeline: linear"
        )


def _check_design(mesh: Any, design: dict[str, Any], N: int, where: str) -> None:
    import numpy as np

    from polarinterp.field.prescribe import check_prescribed
    from polarinterp.field.realisable import check_realisable

    if design["method"] == "prescribed":
        from polarinterp.config.models import PrescribedDesign

        d = PrescribedDesign.model_validate(design)  # as the run reads it (integer keys)
        Iv, given_b, _ = check_prescribed(
            mesh,
            N,
            {s.vertex: s.index for s in d.singularities},
            d.boundary_indices,
            d.generator_indices,
        )
        if d.verify or d.legalize:
            # what the design refuses once it finds its field illegal (no legal field has
            # these indices); the loops' test only when every loop's index is given
            nb = mesh.n_boundary_loops
            Ib = (np.array([given_b[b] for b in range(nb)], dtype=np.int64)
                  if len(given_b) == nb else None)  # fmt: skip
            check_realisable(mesh, N, Iv, Ib)
        return
    from polarinterp.config.models import SmoothestDesign
    from polarinterp.run.keyframes import constraint_angles

    constraint_angles(mesh, SmoothestDesign.model_validate(design).constraints, where)


def preflight_config(resolved: Any, pm: Any, meshes: dict[str, Any] | None = None) -> list[Any]:
    """Everything ``run`` checks before solving, for ``validate``; returns the issues.

    Parameters
    ----------
    resolved : ResolvedConfig
    pm : PolarInterpPluginManager
    meshes : dict, optional
        Meshes built so far, by their resolved spec (a study's cells share them).

    Returns
    -------
    list of ConfigIssue
        Empty when the run can start. Each names the config file and ``mesh`` or
        ``keyframes[i]``.
    """
    from polarinterp.config.errors import ConfigIssue
    from polarinterp.errors import PolarInterpError
    from polarinterp.mesh.factor_cache import budget_from_env
    from polarinterp.run.assembly import build_mesh
    from polarinterp.run.keyframes import load_keyframe

    src = resolved.source
    try:
        budget_from_env()  # as run_config does first
    except PolarInterpError as err:
        return [ConfigIssue(src, "", str(err))]
    factories = _factory_issues(resolved, pm)
    if factories:
        return factories
    try:
        key = resolved.mesh.model_dump_json()
        mesh = meshes.get(key) if meshes is not None else None
        if mesh is None:
            mesh = build_mesh(resolved.mesh, pm)
            if meshes is not None:
                meshes[key] = mesh
        preflight_run(mesh, resolved)
    except PolarInterpError as err:
        return [ConfigIssue(src, "mesh", str(err))]
    issues = []
    for i, k in enumerate(resolved.keyframes):
        where = f"keyframes[{i}]"
        key = f"{where}.design" if k.source == "design" else where  # as run names it
        try:
            if k.source == "design":
                _check_design(mesh, k.design, resolved.N, where)
            else:
                load_keyframe(mesh, k, resolved.N, resolved.seed, where)
        except PolarInterpError as err:
            msg = str(err)
            head, sep, rest = msg.partition(": ")
            if sep and head.startswith(where) and " " not in head:  # it names its key itself
                issues.append(ConfigIssue(src, head, rest))
            else:
                issues.append(ConfigIssue(src, key, msg))
    return issues


def _factory_issues(resolved: Any, pm: Any) -> list[Any]:
    """The chosen stages' and their backends' factories, imported as ``run`` would build
    them (a plugin's lazy target that does not exist fails here, not after the mesh)."""
    from polarinterp.config.errors import ConfigIssue
    from polarinterp.errors import PolarInterpError

    wanted = {}
    for kind, st in resolved.stages.items():
        wanted[("stages", kind, st.name)] = None
        for bk, b in resolved.stage_backends(kind).items():
            wanted[("backends", bk, b.name)] = None
    issues = []
    for what, kind, name in wanted:
        try:
            rec = pm.stage(kind, name) if what == "stages" else pm.backend(kind, name)
            rec.load_factory()
        except PolarInterpError as err:
            issues.append(ConfigIssue(resolved.source, f"{what}.{kind}", str(err)))
    return issues
