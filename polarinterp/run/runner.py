r"""The runner: keyframes → every stage through its interface → a :class:`Result`.

:func:`run_config` is what ``polarinterp run`` executes: resolve the config
(:func:`polarinterp.config.resolve`), assemble it (:func:`polarinterp.run.assemble`),
build the mesh and the keyframes (:mod:`polarinterp.run.keyframes`), run the stages
(:func:`run_stages`), then the quality metrics and the linear baseline's
(:mod:`polarinterp.run.metrics`). The Python API (:mod:`polarinterp.run.api`) takes the
same path from :func:`polarinterp.config.resolve_choices` on.

:func:`run_stages` is the one implementation of the glue between stages. For every
keyframe the preprocessor, then for every segment between consecutive keyframes:

==========================  ================================================================
stage                       its input, built here from what came before
==========================  ================================================================
matcher (§5)                sites and squared geodesic costs of the two keyframes
                            (:func:`polarinterp.numerics.sites.matching_problem`)
splatter (§6.1)             the integral plan, the keyframes' generator indices
boundary_optimizer (§6.2)   the schedule, the keyframes' curvatures and potentials
generator_solver (§7)       :math:`θ_{ex} = ⋆_1 d_0 ψ_v`, the generator crossings
                            (:func:`polarinterp.numerics.crossings.generator_crossings`)
detail_interpolator (§8)    the smooth connection :math:`⋆_1 d_0 ψ_v + Hα`, the sub-edge
                            offsets (:func:`polarinterp.numerics.subedge.detail_offsets`)
reconstructor (§9)          the smooth connection and the detail functions
synchronizer (§9)           the power-form chain with both ends fixed
                            (:mod:`polarinterp.numerics.power_forms`)
magnitude_interpolator      the keyframes' magnitudes
==========================  ================================================================

Every call goes through :meth:`~polarinterp.registry.PolarInterpPluginManager.call_stage`,
so observer hooks see it with its wall time, in the stage's usage scope (the backend calls
it makes are counted for it: :mod:`polarinterp.usage`); the matching costs, the one costly
step of the glue, are timed in the segment's ``statuses["matching_problem"]``.
``pipeline: linear`` runs the Fig. 18 baseline instead (:mod:`polarinterp.run.baseline`).
One concept — the path of a run through the stages — hence one module.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.errors import InputError, SolverError
from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.records import StageContext
from polarinterp.run.assemble import Assembly
from polarinterp.run.keyframes import check_keyframes, keyframe_indices
from polarinterp.run.progress import NullProgress, Progress
from polarinterp.run.report import stage_statuses
from polarinterp.run.result import Result, Segment
from polarinterp.usage import recording, scope

__all__ = ["run_config", "run_stages"]


class _Caller:
    """Calls stages through the plugin manager, accumulating wall time per stage kind."""

    def __init__(
        self, pm: Any, stages: dict[str, Any], context: StageContext, progress: Progress
    ) -> None:
        self.pm, self.stages, self.context, self.progress = pm, stages, context, progress
        self.times: dict[str, dict[str, Any]] = {}

    def __call__(self, kind: str, method: str, *args: Any, segment: int = 0) -> Any:
        stage = self.stages.get(kind)
        if stage is None:
            raise InputError(f"no implementation of stage '{kind}' is registered")
        name = getattr(stage, "name", type(stage).__name__)
        ctx = StageContext(
            run_id=self.context.run_id,
            config=self.context.config,
            segment=segment,
            metadata=self.context.metadata,
        )
        self.progress.stage(kind, name, segment)
        with scope(kind):
            result, seconds = self.pm.call_stage(kind, name, ctx, getattr(stage, method), *args)
        rec = self.times.setdefault(kind, {"name": name, "seconds": 0.0, "calls": 0})
        rec["seconds"] += seconds
        rec["calls"] += 1
        self.progress.stage_done(kind, name, segment, seconds)
        return result


def _segment(
    call: _Caller,
    mesh: TriMesh,
    s: int,
    f0: NRoSyField,
    f1: NRoSyField,
    p0: Any,
    p1: Any,
    n: int,
    first: int,
) -> Segment:
    from polarinterp.numerics.connection import exact_connection, smooth_connection
    from polarinterp.numerics.crossings import generator_crossings
    from polarinterp.numerics.geodesics import site_geodesics
    from polarinterp.numerics.power_forms import chain_synchronization_matrix, power_forms
    from polarinterp.numerics.sites import held_indices, matching_problem
    from polarinterp.numerics.subedge import detail_offsets
    from polarinterp.stages import (
        BoundaryProblem,
        DetailProblem,
        GeneratorProblem,
        MagnitudeProblem,
        ReconstructionProblem,
        SplatProblem,
        SynchronizationProblem,
    )

    N = f0.N
    times = np.arange(n + 1) / n
    matcher = call.stages["matcher"]
    # the splatter's geodesic backend gives the matching costs too (prepared once per mesh)
    geo = getattr(call.stages.get("splatter"), "backends", {}).get("geodesic")
    # §5 matching; its costs (geodesic preparation, site distance fields) are timed
    t_costs = time.perf_counter()
    with scope("matching_problem"):
        i0, i1 = keyframe_indices(mesh, p0), keyframe_indices(mesh, p1)
        held = held_indices(mesh, i0, i1)  # sharp cones keep their least index
        mprob = matching_problem(
            mesh,
            i0,
            i1,
            site_geodesics(mesh, geo),
            loops=getattr(matcher.options, "loops", "all"),
            zero_sites=getattr(matcher.options, "zero_sites", "auto"),
            held=held,
        )
    src, tgt = mprob.sources, mprob.targets
    costs = {"sources": len(src.index), "targets": len(tgt.index),
             "seconds": time.perf_counter() - t_costs}
    mt = call("matcher", "match", mprob, segment=s)
    plan = np.asarray(mt.plan)
    if (
        not np.issubdtype(plan.dtype, np.integer)
        or plan.shape != mprob.cost.shape
        or np.any(plan.sum(axis=1) != src.index)
        or np.any(plan.sum(axis=0) != tgt.index)
    ):
        raise SolverError(
            f"matcher '{matcher.name}' returned a plan that is not integral or "
            "does not meet the marginals (Prop. 5.1)"
        )
    # §6.1 splatting
    sprob = SplatProblem(N, times, src, tgt, plan, p0.generator_indices, p1.generator_indices)
    sched = call("splatter", "splat", mesh, sprob, segment=s)
    if held.any():  # what stays at the sharp cones, in every frame
        sched = replace(sched, vertex_indices=np.asarray(sched.vertex_indices) + held[None, :])
    sums = sched.vertex_indices.sum(axis=1) + sched.boundary_budget.sum(axis=1)
    bad = np.flatnonzero(sums != N * mesh.chi)
    if bad.size:
        raise SolverError(
            f"splatter '{call.stages['splatter'].name}': frame {first + int(bad[0])} breaks "
            f"the index theorem ({int(sums[bad[0]])} != N·χ = {N * mesh.chi})"
        )
    # §6.2 eq. 6
    bprob = BoundaryProblem(N, sched, p0.curvature, p1.curvature, p0.psi_v, p1.psi_v)
    pot = call("boundary_optimizer", "optimize", mesh, bprob, segment=s)
    psi_v = np.asarray(pot.psi_v, dtype=float)
    # §7 eq. 7, with the singularities' crossings of the generator cycles
    crossings = generator_crossings(mesh, sched.vertex_indices, sched.boundary_budget)
    th_ex, g0, g1 = exact_connection(mesh, psi_v), p0.generator_indices, p1.generator_indices
    gprob = GeneratorProblem(N, times, th_ex, g0, g1, crossings)
    gen = call("generator_solver", "solve", mesh, gprob, segment=s)
    alpha = np.asarray(gen.alpha, dtype=float).reshape(n + 1, 2 * mesh.genus)
    gen_indices = np.asarray(gen.indices, dtype=np.int64).reshape(n + 1, -1)
    # §8 eq. 8, the travelling singularities at their exact positions
    conn = smooth_connection(mesh, psi_v, alpha)
    offsets = None if sched.sub_edge is None else detail_offsets(mesh, N, sched.sub_edge)
    dprob = DetailProblem(times, p0.psi_f, p1.psi_f, conn, N, offsets)
    det = call("detail_interpolator", "interpolate", mesh, dprob, segment=s)
    psi_f = np.asarray(det.psi_f, dtype=float)
    # §9 reconstruction
    rprob = ReconstructionProblem(N, conn, psi_f, int(p0.anchor_face))
    rec = call("reconstructor", "reconstruct", mesh, rprob, segment=s)
    phi = np.angle(np.asarray(rec.vectors))
    # §9 eq. 9 on the (weighted) unit power forms
    weights = getattr(call.stages["synchronizer"].options, "weights", "uniform")
    W, z0, zn = power_forms(mesh, N, phi, f0.angles, f1.angles, weights=weights)
    sprob = SynchronizationProblem(
        chain_synchronization_matrix(W),
        np.array([0, n], dtype=np.int64),
        np.array([z0, zn], dtype=np.complex128),
    )
    sync = call("synchronizer", "synchronize", sprob, segment=s)
    angles = phi + np.angle(np.asarray(sync.z))[:, None] / N
    err = max(
        float(np.abs(np.angle(np.exp(1j * N * (angles[k] - f.angles)))).max()) / N
        for k, f in ((0, f0), (n, f1))
    )
    angles[0], angles[n] = f0.angles, f1.angles  # the keyframes themselves, exactly
    mag = call(
        "magnitude_interpolator",
        "interpolate",
        mesh,
        MagnitudeProblem(times, f0.magnitudes, f1.magnitudes),
        segment=s,
    )
    return Segment(
        first=first,
        last=first + n,
        angles=angles,
        magnitudes=np.asarray(mag.magnitudes, dtype=float),
        vertex_indices=np.asarray(sched.vertex_indices, dtype=np.int64),
        boundary_indices=np.asarray(sched.boundary_budget, dtype=np.int64),
        generator_indices=gen_indices,
        # with the changes of I − C no crossing explains, whatever the solver
        statuses={
            **stage_statuses(mt, sched, pot, gen, det, rec, sync, first, crossings),
            "matching_problem": costs,
        },
        reproduction_error=err,
        stages={
            "matching_problem": mprob,
            "matcher": mt,
            "splatter": sched,
            "crossings": crossings,
            "boundary_optimizer": pot,
            "generator_solver": gen,
            "detail_interpolator": det,
            "reconstructor": rec,
            "synchronizer": sync,
            "magnitude_interpolator": mag,
        },
    )


def run_stages(
    mesh: TriMesh,
    keyframes: Sequence[NRoSyField],
    keyframe_frames: Sequence[int],
    assembly: Assembly,
    pm: Any,
    *,
    pipeline: str = "polar",
    context: StageContext | None = None,
    progress: Progress | None = None,
) -> tuple[list[Segment], dict[str, dict[str, Any]]]:
    """Interpolate piecewise through ``keyframes`` placed at frames ``keyframe_frames``.

    Parameters
    ----------
    mesh : TriMesh
    keyframes : sequence of NRoSyField
        Same N, fields of ``mesh``; at least two.
    keyframe_frames : sequence of int
        Strictly increasing frame numbers, starting at 0.
    assembly : Assembly
        The stage instances (:func:`polarinterp.run.assemble`).
    pm : PolarInterpPluginManager
        Observer hooks and timings go through it.
    pipeline : {"polar", "linear"}
    context : StageContext, optional
        Run id, resolved config and metadata for the observer hooks.
    progress : Progress, optional

    Returns
    -------
    segments : list of Segment
    stage_times : dict
        Per stage kind ``{"name", "seconds", "calls"}`` (backend calls: ``assembly.usage``).

    Raises
    ------
    InputError
        Bad keyframes (:func:`check_keyframes`), an unknown pipeline, a missing stage.
    """
    from polarinterp.run.baseline import linear_segment
    from polarinterp.run.keyframes import keyframe_field

    progress = progress or NullProgress()
    kf = check_keyframes(mesh, keyframes, keyframe_frames)
    if pipeline not in ("polar", "linear"):
        raise InputError(f"unknown pipeline {pipeline!r} (choose polar, linear)")
    nseg = len(keyframes) - 1
    context = context or StageContext(run_id=uuid.uuid4().hex)
    context = StageContext(
        run_id=context.run_id,
        config=context.config,
        metadata={
            "mesh": mesh.source,
            "n_faces": mesh.n_faces,
            "n_vertices": mesh.n_vertices,
            "N": keyframes[0].N,
            "frames": kf[-1],
            **dict(context.metadata),
        },
    )
    call = _Caller(pm, assembly.stages, context, progress)
    progress.start(0 if pipeline == "linear" else len(keyframes) + 8 * nseg, kf[-1] + 1)
    with recording(assembly.usage):  # every backend call, by the stage that made it
        if pipeline == "linear":
            segments = [
                linear_segment(mesh, keyframes[s], keyframes[s + 1], kf[s + 1] - kf[s], kf[s])
                for s in range(nseg)
            ]
            return segments, call.times
        polars = [
            call("preprocessor", "decompose", mesh, keyframe_field(mesh, f), segment=max(i - 1, 0))
            for i, f in enumerate(keyframes)
        ]
        segments = [
            _segment(
                call,
                mesh,
                s,
                keyframes[s],
                keyframes[s + 1],
                polars[s],
                polars[s + 1],
                kf[s + 1] - kf[s],
                kf[s],
            )
            for s in range(nseg)
        ]
    return segments, call.times


def run_config(
    config: Any,
    *,
    pm: Any | None = None,
    progress: Progress | None = None,
    baseline: bool | None = None,
    mesh_factory: Callable[..., TriMesh] | None = None,
) -> Result:
    """Run a config end to end (no files written; see :mod:`polarinterp.run.outputs`).

    Parameters
    ----------
    config : RunConfig, ResolvedConfig, str or Path
        A config object or a YAML file.
    pm : PolarInterpPluginManager, optional
        Default: a fresh :func:`~polarinterp.registry.get_plugin_manager`.
    progress : Progress, optional
    baseline : bool, optional
        Compute the linear baseline's metrics (default: the config's ``output.baseline``).
    mesh_factory : callable, optional
        Replaces :func:`~polarinterp.run.assemble.build_mesh` (same arguments), e.g. a
        study's per-worker cache of prepared meshes (:mod:`polarinterp.study.cache`).

    Returns
    -------
    Result

    Raises
    ------
    ConfigValidationError
        The config does not resolve.
    InputError, TopologyError, SolverError
        Bad keyframes, incompatible indices, a failed solve.
    """
    from polarinterp.config import ResolvedConfig, load_config, resolve
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run.assemble import assemble, build_mesh
    from polarinterp.run.keyframes import load_keyframe
    from polarinterp.run.metrics import baseline_metrics, evaluate
    from polarinterp.run.preflight import preflight_run

    t_start = time.perf_counter()
    progress = progress or NullProgress()
    pm = pm or get_plugin_manager()
    if isinstance(config, (str, Path)):
        config = load_config(config)
    resolved = config if isinstance(config, ResolvedConfig) else resolve(config, pm)
    if resolved.pipeline == "polar" and resolved.missing_stages:
        raise InputError(
            "no implementation registered for stage(s): " + ", ".join(resolved.missing_stages)
        )
    setup: dict[str, float] = {}
    t = time.perf_counter()
    progress.message("backends")
    assembly = assemble(resolved.choices, pm)
    setup["backends"] = time.perf_counter() - t
    t = time.perf_counter()
    progress.message("mesh")
    with recording(assembly.usage, "setup"):
        mesh = (mesh_factory or build_mesh)(resolved.mesh, pm, assembly.backend("poisson"))
        preflight_run(mesh, resolved)  # interior vertex (polar), memory estimate vs available
        setup["mesh"] = time.perf_counter() - t
        t = time.perf_counter()
        progress.message("keyframes")
        keyframes = [
            load_keyframe(mesh, k, resolved.N, resolved.seed, f"keyframes[{i}]")
            for i, k in enumerate(resolved.keyframes)
        ]
    keyframe_frames = [k.frame_index for k in resolved.keyframes]
    setup["keyframes"] = time.perf_counter() - t
    run_id = uuid.uuid4().hex
    segments, stage_times = run_stages(
        mesh,
        keyframes,
        keyframe_frames,
        assembly,
        pm,
        pipeline=resolved.pipeline,
        context=StageContext(run_id=run_id, config=resolved.model_dump(mode="json")),
        progress=progress,
    )
    n = keyframe_frames[-1]
    res = Result(
        mesh=mesh,
        N=resolved.N,
        times=np.arange(n + 1) / n,
        keyframe_frames=keyframe_frames,
        keyframes=keyframes,
        segments=segments,
        resolved=resolved,
        choices=resolved.choices,
        stage_times=stage_times,
        setup_times=setup,
        run_id=run_id,
        usage=assembly.usage,
    )
    t = time.perf_counter()
    progress.frame("metrics", 0, res.n_frames)
    with recording(assembly.usage, "metrics"):
        res.metrics = evaluate(res)
        progress.frame("metrics", res.n_frames, res.n_frames)
        setup["metrics"] = time.perf_counter() - t
        if resolved.output.baseline if baseline is None else baseline:
            t = time.perf_counter()
            res.baseline = []
            for s, seg in enumerate(segments):
                progress.frame("baseline", seg.first, res.n_frames)
                b = baseline_metrics(mesh, keyframes[s], keyframes[s + 1], seg.last - seg.first)
                res.baseline.append(dict(b, first_frame=seg.first, last_frame=seg.last))
            progress.frame("baseline", res.n_frames, res.n_frames)
            setup["baseline"] = time.perf_counter() - t
    res.wall_time = time.perf_counter() - t_start
    return res
