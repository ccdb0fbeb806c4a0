"""Real stage inputs for the conformance kit: every problem a run hands each stage.

:func:`pipeline_case` runs polarinterp's reference stages (the exact built-ins) through
the runner (:func:`polarinterp.run.run_stages`) on a small generated mesh and records the
arguments of every stage call. The kit then calls a plugin's stage on exactly those
inputs — the inputs it will get in a real run — and compares with the reference.

=========  =================  ==============================================================
case       mesh               what it exercises
=========  =================  ==============================================================
annulus    ``annulus:4``      two boundary loops: a +1 singularity merges into a loop
                              (loop budgets, eq. 6 active, point ↔ loop transfers)
torus      ``torus:16``       genus 1: a ± pair moves across (generators, eq. 7, harmonic part)
disk4      ``disk:6``         N = 4, four +1 singularities become −1 (N > 1, index theorem)
=========  =================  ==============================================================

Cases are built once per process (``functools.cache``); ~0.2 s each.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh

__all__ = ["CASES", "REFERENCE_STAGES", "PipelineCase", "pipeline_case"]

#: Case names of :func:`pipeline_case`.
CASES: tuple[str, ...] = ("annulus", "torus", "disk4")

#: The reference implementations the cases are run with (exact ones; no optional module).
REFERENCE_STAGES: dict[str, Any] = {
    "preprocessor": "polar",
    "matcher": "flow",
    "splatter": {"name": "geodesic", "options": {"spread": True}},
    "boundary_optimizer": "exact",
    "generator_solver": "dp",
    "detail_interpolator": {"name": "closed", "options": {"legalize": False}},
    "reconstructor": "tree",
    "synchronizer": "chain",
    "magnitude_interpolator": "log",
}


@dataclass
class PipelineCase:
    """One reference run, with the arguments and results of every stage call.

    Attributes
    ----------
    name : str
    mesh : TriMesh
    N : int
    keyframes : list of NRoSyField
    calls : dict
        Stage kind → list of ``(args, result)`` of each call, in call order (the
        preprocessor once per keyframe, every other stage once).
    """

    name: str
    mesh: TriMesh
    N: int
    keyframes: list[NRoSyField]
    calls: dict[str, list[tuple[tuple[Any, ...], Any]]] = field(default_factory=dict)

    def args(self, kind: str, i: int = 0) -> tuple[Any, ...]:
        """The arguments of the ``i``-th call of stage ``kind``."""
        return self.calls[kind][i][0]

    def result(self, kind: str, i: int = 0) -> Any:
        """The reference result of the ``i``-th call of stage ``kind``."""
        return self.calls[kind][i][1]


class _Recording:
    """Delegates to a stage and records the arguments and result of its stage method."""

    def __init__(self, stage: Any, method: str, log: list[tuple[tuple[Any, ...], Any]]) -> None:
        self._stage, self._method, self._log = stage, method, log

    def __getattr__(self, attr: str) -> Any:
        value = getattr(self._stage, attr)
        if attr != self._method:
            return value

        def recorded(*args: Any) -> Any:
            result = value(*args)
            self._log.append((args, result))
            return result

        return recorded


_METHODS = {
    "preprocessor": "decompose",
    "matcher": "match",
    "splatter": "splat",
    "boundary_optimizer": "optimize",
    "generator_solver": "solve",
    "detail_interpolator": "interpolate",
    "reconstructor": "reconstruct",
    "synchronizer": "synchronize",
    "magnitude_interpolator": "interpolate",
}


def _keyframes(name: str) -> tuple[TriMesh, int, list[NRoSyField]]:
    from polarinterp.field.design import design_from_indices

    def nearest(mesh: TriMesh, p: tuple[float, float, float]) -> int:
        inner = np.flatnonzero(mesh.interior_vertices)
        return int(inner[np.argmin(np.linalg.norm(mesh.V[inner] - np.asarray(p), axis=1))])

    if name == "annulus":
        m = TriMesh.builtin("annulus:4")
        f0 = design_from_indices(m, 1, {nearest(m, (0.7, 0.0, 0.0)): 1}, boundary=[-1, 0]).field
        f1 = design_from_indices(m, 1, {}, boundary=[0, 0]).field
        return m, 1, [f0, f1]
    if name == "torus":
        m = TriMesh.builtin("torus:16")
        pair0 = {nearest(m, (1.0, 0.0, 0.4)): 1, nearest(m, (1.0, 0.0, -0.4)): -1}
        pair1 = {nearest(m, (-1.0, 0.0, 0.4)): 1, nearest(m, (-1.0, 0.0, -0.4)): -1}
        f0 = design_from_indices(m, 1, pair0).field
        f1 = design_from_indices(m, 1, pair1, theta0=0.7).field
        return m, 1, [f0, f1]
    if name == "disk4":
        m = TriMesh.builtin("disk:6")
        pts = [(0.45 * np.cos(a), 0.45 * np.sin(a), 0.0) for a in np.arange(4) * np.pi / 2 + 0.4]
        f0 = design_from_indices(m, 4, {nearest(m, p): 1 for p in pts}).field
        f1 = design_from_indices(m, 4, {nearest(m, p): -1 for p in pts}, theta0=0.3).field
        return m, 4, [f0, f1]
    raise KeyError(f"unknown pipeline case {name!r}; choose one of: {', '.join(CASES)}")


@cache
def pipeline_case(name: str, frames: int = 4) -> PipelineCase:
    """The reference run ``name`` (one of :data:`CASES`) with ``frames`` intervals.

    Parameters
    ----------
    name : str
    frames : int, default 4

    Returns
    -------
    PipelineCase
    """
    from polarinterp.config import resolve_choices
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run.assembly import assemble
    from polarinterp.run.runner import run_stages

    mesh, N, keyframes = _keyframes(name)
    pm = get_plugin_manager(autoload=False)
    choices = resolve_choices(
        REFERENCE_STAGES, {"geodesic": "dijkstra", "poisson": "scipy-direct"}, pm,
        source="<polarinterp.testing>",
    )
    assembly = assemble(choices, pm)
    case = PipelineCase(name=name, mesh=mesh, N=N, keyframes=keyframes)
    for kind, stage in list(assembly.stages.items()):
        log = case.calls.setdefault(kind, [])
        assembly.stages[kind] = _Recording(stage, _METHODS[kind], log)
    run_stages(mesh, keyframes, [0, frames], assembly, pm)
    return case
