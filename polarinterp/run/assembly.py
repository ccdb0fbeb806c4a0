"""The one stage assembly: resolved choices → backend and stage instances → the mesh.

Both the YAML path (:func:`polarinterp.run.run_config`) and the Python API
(:func:`polarinterp.run.interpolate`) resolve their choices
(:class:`~polarinterp.config.ResolvedChoices`) and build them here:

1. every distinct backend is instantiated **once** (equal kind, name and options share
   one instance, so a stage's own ``lp`` backend and the run-wide one are the same object
   when they agree);
2. every stage is created by its record with its options and the backends it needs
   (its ``backend_kind`` and its ``uses`` kinds);
3. the mesh is built (a file, or a built-in record) with the run-wide ``poisson``
   backend, so ``Δ0`` and the face Laplacian are factorised once per run.

The assembly carries the run's :class:`~polarinterp.usage.UsageRecorder`: the runner
records into it which backends every stage called (``report.json``
``plugins.stages.<kind>.uses``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from polarinterp.config.resolved import ResolvedBackend, ResolvedChoices, ResolvedMesh
from polarinterp.mesh import TriMesh
from polarinterp.registry import PolarInterpPluginManager
from polarinterp.usage import UsageRecorder

__all__ = ["Assembly", "assemble", "build_mesh"]


def _key(b: ResolvedBackend) -> tuple[str, str, str]:
    return (b.kind, b.name, json.dumps(b.options, sort_keys=True))


@dataclass
class Assembly:
    """The instances a run calls.

    Attributes
    ----------
    choices : ResolvedChoices
        What was assembled.
    stages : dict of str to Stage
        Stage kind → instance, in pipeline order.
    instances : dict
        Every distinct backend instance, keyed by ``(kind, name, json-of-options)``.
    usage : UsageRecorder
        The backend calls of the run, by stage (filled in while the runner runs).
    mesh_factors : tuple of str
        The mesh factorisations the stages declare they may use
        (:attr:`StageRecord.mesh_factors <polarinterp.records.StageRecord.mesh_factors>`),
        in pipeline order, each once.
    """

    choices: ResolvedChoices
    stages: dict[str, Any]
    instances: dict[tuple[str, str, str], Any] = field(default_factory=dict)
    usage: UsageRecorder = field(default_factory=UsageRecorder)
    mesh_factors: tuple[str, ...] = ()

    def backend(self, kind: str) -> Any | None:
        """The run-wide backend instance of ``kind`` (``None`` if there is none)."""
        b = self.choices.backends.get(kind)
        return None if b is None else self.instances[_key(b)]


def assemble(choices: ResolvedChoices, pm: PolarInterpPluginManager) -> Assembly:
    """Instantiate every backend once and every stage with its backends.

    Parameters
    ----------
    choices : ResolvedChoices
        From :func:`polarinterp.config.resolve` (``resolved.choices``) or
        :func:`polarinterp.config.resolve_choices`.
    pm : PolarInterpPluginManager
        The manager the choices were resolved against.

    Returns
    -------
    Assembly
    """
    instances: dict[tuple[str, str, str], Any] = {}
    wanted = list(choices.backends.values()) + [
        s.backend for s in choices.stages.values() if s.backend is not None
    ]
    for b in wanted:
        if _key(b) not in instances:
            instances[_key(b)] = pm.create_backend(b.kind, b.name, b.options)
    stages = {
        kind: pm.create_stage(
            kind,
            s.name,
            s.options,
            {k: instances[_key(b)] for k, b in choices.stage_backends(kind).items()},
        )
        for kind, s in choices.stages.items()
    }
    declared = [f for k, s in choices.stages.items() for f in pm.stage(k, s.name).mesh_factors]
    return Assembly(choices=choices, stages=stages, instances=instances,
                    mesh_factors=tuple(dict.fromkeys(declared)))  # fmt: skip


def build_mesh(
    spec: ResolvedMesh, pm: PolarInterpPluginManager, poisson: Any | None = None
) -> TriMesh:
    """Load (a file) or build (a mesh record) a resolved mesh.

    A mesh from a third-party record is validated like a file (``validate_mesh``).

    Parameters
    ----------
    spec : ResolvedMesh
    pm : PolarInterpPluginManager
    poisson : PoissonSolver, optional
        The backend of the mesh's factorisations (the run-wide one).

    Returns
    -------
    TriMesh
    """
    if spec.path is not None:
        built = TriMesh.load(spec.path)  # validated by the reader
        trusted = True
    else:
        assert spec.name is not None
        built = pm.mesh(spec.name).create(spec.options)
        trusted = spec.provider is not None and spec.provider.builtin  # generated meshes
    return TriMesh(built.V, built.F, source=built.source, validate=not trusted, poisson=poisson)
