"""Splatter ``geodesic`` (§6.1-6.2): matched indices dragged along geodesic paths.

A thin adapter over :func:`polarinterp.pipeline.splatting.splat`. The vertex paths come
from the stage's ``geodesic`` backend, prepared once per mesh and shared with the
runner's matching costs (:func:`polarinterp.plugins._common.site_geodesics`); a
backend without distance fields (``edge-flip``) gets its loop end points from shortest
edge paths.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from polarinterp.plugins._common import site_geodesics, sites_to_list
from pydantic import BaseModel, ConfigDict, model_validator

from polarinterp.errors import InputError
from polarinterp.stages.splatter import CurvatureSchedule, SplatProblem, Splatter

if TYPE_CHECKING:
    from polarinterp.mesh import TriMesh

__all__ = ["GeodesicSplatter", "GeodesicSplatterOptions", "sites_to_list"]


class GeodesicSplatterOptions(BaseModel):
    """Options of ``geodesic``.

    Attributes
    ----------
    loop_times : (float, float) or None, default (0.25, 0.75)
        The paper's timing rule: loop → point transfers leave the loop's budget at
        ``τ1``, point → loop ones are absorbed at ``τ2`` (loop → loop travel during
        ``[τ1, τ2]``); ``None`` means ``(0, 1)`` (no waiting).
    spread : bool or "auto", default "auto"
        In the frames ``1..n-1``, split vertices holding more than one same-sign unit
        (overlapping paths) onto the nearest free interior vertices, so principal
        matching recovers every singularity: ``auto`` only where the stacked index
        cannot be held legally at all (elsewhere the detail interpolators' legalisation
        keeps it, and no unit jumps away and back); ``True`` everywhere; ``False`` snaps
        only (the paper).
    sub_edge : bool, default True
        Record where each travelling index is between its snapped vertex and the next
        (``CurvatureSchedule.sub_edge``), so the field moves continuously between snaps
        (``docs/continuity.md``); ``False``: the field changes only when a snap does
        (the paper).
    generator_changes : {"jump", "pair"}, default "jump"
        When the keyframes' generator indices differ by more than the singularities'
        crossings of the cycles explain: ``jump`` leaves the change to the generator
        solver, which makes it once per cycle, in one frame (reported as
        ``forced_generator_changes`` and left out of the spike ratio); ``pair`` adds a
        ``±1`` pair per unit that travels once around the handle and annihilates, so the
        field stays continuous (more total variation, and on meshes crowded with
        singularities the legalisation may need long or fail).
    """

    model_config = ConfigDict(extra="forbid")

    loop_times: tuple[float, float] | None = (0.25, 0.75)
    spread: bool | Literal["auto"] = "auto"
    sub_edge: bool = True
    generator_changes: Literal["jump", "pair"] = "jump"

    @model_validator(mode="after")
    def _order(self) -> GeodesicSplatterOptions:
        if self.loop_times is not None:
            t1, t2 = self.loop_times
            if not 0.0 <= t1 < t2 <= 1.0:
                raise ValueError(f"loop_times must satisfy 0 <= t1 < t2 <= 1, got {t1}, {t2}")
        return self


def _generator_ends(problem: SplatProblem) -> tuple[np.ndarray, np.ndarray] | None:
    """``(I^0, I^n)`` of the problem, or ``None`` when the runner gave none."""
    g0 = getattr(problem, "generator_start", None)
    g1 = getattr(problem, "generator_end", None)
    if g0 is None or g1 is None:
        return None
    return np.asarray(g0, dtype=np.int64), np.asarray(g1, dtype=np.int64)


class GeodesicSplatter(Splatter):
    """Indices move at constant speed along geodesic vertex paths, snapped to vertices."""

    name: ClassVar[str] = "geodesic"
    Options: ClassVar[type[BaseModel]] = GeodesicSplatterOptions
    backend_kind: ClassVar[str | None] = "geodesic"
    required_capabilities: ClassVar[frozenset[str]] = frozenset({"paths"})
    capabilities: ClassVar[frozenset[str]] = frozenset({"paper"})

    def splat(self, mesh: TriMesh, problem: SplatProblem) -> CurvatureSchedule:
        """Per-frame indices and loop budgets (see :class:`Splatter`).

        Raises
        ------
        InputError
            ``times`` not uniform on ``[0, 1]`` (the paths are traversed at constant
            speed in frame numbers).
        """
        from polarinterp.pipeline.matching import Matching as PipelineMatching
        from polarinterp.pipeline.splatting import splat

        times = np.asarray(problem.times, dtype=float)
        n = times.shape[0] - 1
        if n < 1 or not np.allclose(times, np.arange(n + 1) / n, atol=1e-12):
            raise InputError("splatter 'geodesic': times must be uniform k/n on [0, 1]")
        src, tgt = sites_to_list(problem.sources), sites_to_list(problem.targets)
        plan = np.asarray(problem.plan, dtype=np.int64)
        matching = PipelineMatching(
            sources=src,
            targets=tgt,
            q0=np.asarray(problem.sources.index, dtype=np.int64),
            q1=np.asarray(problem.targets.index, dtype=np.int64),
            plan=plan,
            cost=np.zeros(plan.shape),
            objective=0.0,
            status="optimal",
            solver="",
            integrality_gap=0.0,
            integral=True,
        )
        sg = site_geodesics(mesh, self.backends.get("geodesic"))
        sp_ = splat(
            mesh,
            matching,
            n,
            loop_times=self.options.loop_times,  # type: ignore[attr-defined]
            geodesics=sg,
            spread=self.options.spread,  # type: ignore[attr-defined]
            generator_indices=_generator_ends(problem),
            generator_changes=self.options.generator_changes,  # type: ignore[attr-defined]
            N=int(problem.N),
        )
        return CurvatureSchedule(
            times=times.copy(),
            vertex_indices=np.asarray(sp_.vertex, dtype=np.int64),
            boundary_budget=np.asarray(sp_.budget, dtype=np.int64),
            paths=tuple(np.asarray(p[3], dtype=np.int64) for p in sp_.paths),
            sub_edge=sp_.sub_edge if self.options.sub_edge else None,  # type: ignore[attr-defined]
        )
