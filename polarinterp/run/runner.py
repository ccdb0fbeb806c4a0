r"""The runner: keyframes → every stage through its interface → a :class:`Result`.

:func:`run_config` is what ``polarinterp run`` executes: resolve the config
(:func:`polarinterp.config.resolve`), assemble it (:func:`polarinterp.run.assembly`),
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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.errors import InputError, Interrupted, SolverError, in_context
from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.records import StageContext, stage_label
from polarinterp.run.assembly import Assembly
from polarinterp.run.contracts import check_result, stage_failure
from polarinterp.run.frame_pass import FramePlan
from polarinterp.run.keyframes import check_keyframes, keyframe_indices
from polarinterp.run.progress import NullProgress, Progress
from polarinterp.run.report import stage_statuses
from polarinterp.run.result import Result, Segment
from polarinterp.run.timing import Clock
from polarinterp.usage import recording, scope

__all__ = ["run_config", "run_stages"]


def forced_steps(indices: np.ndarray, crossings: np.ndarray | None) -> list[int]:
    """Steps ``k → k+1`` of a segment where a generator index changes more than the
    crossings explain (:func:`polarinterp.numerics.crossings.forced_changes`): eq. 9's
    chain is cut at one of them (:func:`polarinterp.run.frame_pass.frame_pass`)."""
    if crossings is None:
        return []
    from polarinterp.numerics.crossings import forced_changes

    return sorted({int(fc["frame"]) - 1 for fc in forced_changes(indices, crossings)})


class _Caller:
    """Calls stages through the plugin manager, accumulating wall time per stage kind."""

    def __init__(
        self, pm: Any, stages: dict[str, Any], context: StageContext, progress: Progress,
        n_frames: int = 0, providers: dict[str, Any] | None = None,
    ) -> None:
        self.pm, self.stages, self.context, self.progress = pm, stages, context, progress
        self.n_frames = n_frames
        self.providers = providers or {}  # stage kind → ProviderInfo (for messages)
        self.frames: Any = None  # the run's frame store (Segment.angles reads it)
        self.times: dict[str, dict[str, Any]] = {}
        self._segment_seconds: dict[tuple[str, int], float] = {}

    def _name(self, kind: str) -> str:
        stage = self.stages.get(kind)
        if stage is None:
            raise InputError(f"no implementation of stage '{kind}' is registered")
        return getattr(stage, "name", type(stage).__name__)

    def run(self, kind: str, fn: Callable[..., Any], *args: Any, segment: int = 0,
            quiet: bool = True) -> Any:  # fmt: skip
        """``fn(*args)`` as a call of stage ``kind``: observed, timed, in its usage scope.

        ``quiet``: no progress line (a block of a streamed stage; :meth:`done` reports
        the segment's total once).
        """
        name = self._name(kind)
        ctx = StageContext(
            run_id=self.context.run_id,
            config=self.context.config,
            segment=segment,
            metadata=self.context.metadata,
        )
        if not quiet:
            self.progress.stage(kind, name, segment)
        label = self.label(kind)
        try:
            with scope(kind):
                result, seconds = self.pm.call_stage(kind, name, ctx, fn, *args)
        except BaseException as err:  # a plugin's bug is named; ours and interrupts pass
            failure = stage_failure(label, self.builtin(kind), err)
            if failure is err:
                raise
            raise failure from err
        check_result(label, kind, getattr(fn, "__name__", ""), args, result,
                     finite=not self.builtin(kind))  # fmt: skip
        rec = self.times.setdefault(kind, {"name": name, "seconds": 0.0, "calls": 0})
        rec["seconds"] += seconds
        rec["calls"] += 1
        key = (kind, segment)
        self._segment_seconds[key] = self._segment_seconds.get(key, 0.0) + seconds
        if not quiet:
            self.progress.stage_done(kind, name, segment, seconds)
        return result

    def builtin(self, kind: str) -> bool:
        """Whether stage ``kind``'s implementation is polarinterp's own."""
        prov = self.providers.get(kind)
        return prov is None or bool(prov.builtin)

    def label(self, kind: str) -> str:
        """``"synchronizer 'damped' (polarinterp-damped 0.1.0)"``: the stage for messages."""
        base = stage_label(kind, self._name(kind))
        prov = self.providers.get(kind)
        if prov is None or prov.builtin:
            return base
        who = prov.distribution or prov.plugin
        return f"{base} ({who} {prov.version})" if prov.version else f"{base} ({who})"

    def done(self, kind: str, segment: int) -> None:
        """Report a streamed stage's segment total (its blocks were called quietly)."""
        seconds = self._segment_seconds.get((kind, segment), 0.0)
        self.progress.stage_done(kind, self._name(kind), segment, seconds)

    def __call__(self, kind: str, method: str, *args: Any, segment: int = 0,
                 quiet: bool = False) -> Any:  # fmt: skip
        stage = self.stages.get(kind)
        if stage is None:
            raise InputError(f"no implementation of stage '{kind}' is registered")
        return self.run(kind, getattr(stage, method), *args, segment=segment, quiet=quiet)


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
    plan: FramePlan,
    sinks: list[Any],
    clock: Clock,
    last: bool = True,
) -> Segment:
    with clock("runner.imports"):  # the numerics' first import is a run's, too
        from polarinterp.field.frame_indices import compact_indices
        from polarinterp.numerics.connection import exact_connection, smooth_connection
        from polarinterp.numerics.crossings import generator_crossings
        from polarinterp.numerics.geodesics import GEODESIC_FACTOR_PREFIX, site_geodesics
        from polarinterp.numerics.sites import held_indices, keyframe_sites, matching_problem
        from polarinterp.numerics.subedge import detail_offsets
        from polarinterp.run.frame_pass import frame_pass
        from polarinterp.stages import (
            BoundaryProblem,
            DetailProblem,
            GeneratorProblem,
            SplatProblem,
        )
        from polarinterp.stages.frames import as_frames

    N = f0.N
    times = np.arange(n + 1) / n
    matcher = call.stages["matcher"]
    # the splatter's geodesic backend gives the matching costs too (prepared once per mesh)
    geo = getattr(call.stages.get("splatter"), "backends", {}).get("geodesic")
    # §5 matching; its costs (geodesic preparation, site distance fields) are timed
    t_costs = time.perf_counter()
    with scope("matching_problem"):
        sg = site_geodesics(mesh, geo)  # prepared below only if a distance is needed
        with clock("runner.matching_problem"):
            i0, i1 = keyframe_indices(mesh, p0), keyframe_indices(mesh, p1)
            held = held_indices(mesh, i0, i1)  # sharp cones keep their least index
            loops = getattr(matcher.options, "loops", "all")
            zero_sites = getattr(matcher.options, "zero_sites", "auto")
            sites = keyframe_sites(mesh, i0, i1, loops=loops, zero_sites=zero_sites, held=held)
        with clock("runner.geodesic_preparation"):  # 0 when no distance is needed
            if sg.needs_fields(sites[0].as_list(), sites[1].as_list()):
                sg.prepare()
        with clock("runner.matching_problem"):
            mprob = matching_problem(
                mesh, i0, i1, sg, loops=loops, zero_sites=zero_sites, held=held, sites=sites
            )
    src, tgt = mprob.sources, mprob.targets
    costs = {"sources": len(src.index), "targets": len(tgt.index),
             "seconds": time.perf_counter() - t_costs}
    mt = call("matcher", "match", mprob, segment=s)
    plan_ = np.asarray(mt.plan)
    if (
        not np.issubdtype(plan_.dtype, np.integer)
        or plan_.shape != mprob.cost.shape
        or np.any(plan_.sum(axis=1) != src.index)
        or np.any(plan_.sum(axis=0) != tgt.index)
    ):
        raise SolverError(
            f"matcher '{matcher.name}' returned a plan that is not integral or "
            "does not meet the marginals (Prop. 5.1)"
        )
    # §6.1 splatting
    sprob = SplatProblem(N, times, src, tgt, plan_, p0.generator_indices, p1.generator_indices)
    sched = call("splatter", "splat", mesh, sprob, segment=s)
    if last:  # no later matching or splatting needs the geodesic factors
        mesh.factors.release(GEODESIC_FACTOR_PREFIX)
    with clock("runner.checks"):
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
    with clock("runner.crossings"):
        crossings = generator_crossings(mesh, sched.vertex_indices, sched.boundary_budget)
    with clock("runner.connection"):  # lazy (rows on demand) unless one block holds all
        th_ex = as_frames((n + 1, mesh.n_edges), float,
                          lambda a, b: exact_connection(mesh, psi_v[a:b]), plan.block)  # fmt: skip
        # without generators eq. 8's connection is this one (``smooth_connection`` adds
        # no harmonic part): a copy, made before the generator solver sees it
        conn0 = th_ex.copy() if mesh.genus == 0 and isinstance(th_ex, np.ndarray) else None
    g0, g1 = p0.generator_indices, p1.generator_indices
    gprob = GeneratorProblem(N, times, th_ex, g0, g1, crossings)
    gen = call("generator_solver", "solve", mesh, gprob, segment=s)
    del th_ex, gprob
    alpha = np.asarray(gen.alpha, dtype=float).reshape(n + 1, 2 * mesh.genus)
    gen_indices = np.asarray(gen.indices, dtype=np.int64).reshape(n + 1, -1)
    # from here on only the metrics and the result read the prescribed vertex indices:
    # kept in the smallest integer dtype that holds them (exact; (n+1, |V|), the largest
    # array a result keeps)
    sched = replace(sched, vertex_indices=compact_indices(sched.vertex_indices))
    for sink in sinks:  # the metrics compare each frame with what is prescribed
        if hasattr(sink, "prescribe"):
            sink.prescribe(first, sched.vertex_indices, sched.boundary_budget, gen_indices)
    # §8 eq. 8, the travelling singularities at their exact positions
    with clock("runner.connection"):
        conn = conn0 if conn0 is not None else as_frames(
            (n + 1, mesh.n_edges), float,
            lambda a, b: smooth_connection(mesh, psi_v[a:b], alpha[a:b]), plan.block, memo=True,
        )  # fmt: skip
        del conn0
    with clock("runner.offsets"):
        offsets = None
        if sched.sub_edge is not None and getattr(sched.sub_edge, "nnz", 1):  # no flow: none
            flow = sched.sub_edge
            offsets = as_frames(
                (n + 1, mesh.n_faces), float,
                lambda a, b: detail_offsets(mesh, N, flow[a:b]), plan.block,
            )  # fmt: skip
    dprob = DetailProblem(times, p0.psi_f, p1.psi_f, conn, N, offsets)
    # §9: reconstruction, eq. 9, magnitudes; the frames go to the sinks
    cut = forced_steps(gen_indices, crossings) if mesh.genus else []
    out = frame_pass(call, mesh, s, f0, f1, p0, first, conn, dprob, plan, sinks, clock, cut)
    det, rec, sync, mag = (out[k] for k in ("detail_interpolator", "reconstructor",
                                            "synchronizer", "magnitude_interpolator"))  # fmt: skip
    del conn, dprob, offsets
    with clock("runner.statuses"):
        statuses = {  # with the changes of I − C no crossing explains, whatever the solver
            **stage_statuses(mt, sched, pot, gen, det, rec, sync, first, crossings),
            "matching_problem": costs,
        }
    store = call.frames
    return Segment(
        first=first,
        last=first + n,
        angles=_rows(store, first, n, "angles"),
        magnitudes=_rows(store, first, n, "magnitudes"),
        vertex_indices=sched.vertex_indices,
        boundary_indices=np.asarray(sched.boundary_budget, dtype=np.int64),
        generator_indices=gen_indices,
        statuses=statuses,
        reproduction_error=out["reproduction_error"],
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


def _rows(store: Any, first: int, n: int, what: str) -> Any:
    """A segment's frames ``first..first+n`` of ``store``: a view, or rows read on demand."""
    from polarinterp.run.frames import MemoryFrames
    from polarinterp.stages.frames import FrameArray

    if isinstance(store, MemoryFrames):
        return getattr(store, what)(first, first + n + 1)
    return FrameArray((n + 1, store.n_faces), float,
                      lambda a, b: getattr(store, what)(first + a, first + b), 64)  # fmt: skip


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
    sinks: Sequence[Any] = (),
    frames: Any = None,
    plan: FramePlan | None = None,
    clock: Clock | None = None,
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
        The stage instances (:func:`polarinterp.run.assembly`).
    pm : PolarInterpPluginManager
        Observer hooks and timings go through it.
    pipeline : {"polar", "linear"}
    context : StageContext, optional
        Run id, resolved config and metadata for the observer hooks.
    progress : Progress, optional
    sinks : sequence of FrameSink
        Every final frame goes to each, once, in order (:mod:`polarinterp.run.frames`):
        metrics, output files.
    frames : FrameStore, optional
        Where the segments read their frames (``Segment.angles``); default: a
        :class:`~polarinterp.run.frames.MemoryFrames` that also receives them (today's
        in-memory result).
    plan : FramePlan, optional
        Frames per block and what is kept (:mod:`polarinterp.run.frame_pass`); default:
        :func:`~polarinterp.run.frame_pass.auto_block` frames, everything kept.
    clock : Clock, optional
        Receives the runner's own times (``runner.*``) and the sinks' (their labels).

    Returns
    -------
    segments : list of Segment
    stage_times : dict
        Per stage kind ``{"name", "seconds", "calls"}`` (backend calls: ``assembly.usage``;
        a stage called per block of frames counts one call per block).

    Raises
    ------
    InputError
        Bad keyframes (:func:`check_keyframes`), an unknown pipeline, a missing stage.
    """
    from polarinterp.run.baseline import linear_segment
    from polarinterp.run.frame_pass import auto_block
    from polarinterp.run.frames import MemoryFrames
    from polarinterp.run.keyframes import keyframe_field

    progress = progress or NullProgress()
    clock = clock or Clock()
    kf = check_keyframes(mesh, keyframes, keyframe_frames)
    if pipeline not in ("polar", "linear"):
        raise InputError(f"unknown pipeline {pipeline!r} (choose polar, linear)")
    nseg = len(keyframes) - 1
    plan = plan or FramePlan(block=auto_block(mesh.n_faces))
    sinks = list(sinks)
    if frames is None:
        frames = MemoryFrames(kf[-1] + 1, mesh.n_faces)
        sinks.append(frames)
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
    providers = {k: st.provider for k, st in assembly.choices.stages.items()}
    call = _Caller(pm, assembly.stages, context, progress, kf[-1] + 1, providers)
    call.frames = frames
    progress.start(0 if pipeline == "linear" else len(keyframes) + 8 * nseg, kf[-1] + 1)
    with recording(assembly.usage):  # every backend call, by the stage that made it
        if pipeline == "linear":
            segments = []
            for s in range(nseg):
                n = kf[s + 1] - kf[s]
                seg = linear_segment(mesh, keyframes[s], keyframes[s + 1], n, kf[s],
                                     sinks=sinks, block=plan.block, clock=clock)  # fmt: skip
                seg.angles = _rows(frames, kf[s], n, "angles")
                seg.magnitudes = _rows(frames, kf[s], n, "magnitudes")
                segments.append(seg)
            _close(sinks, clock)
            return segments, call.times
        polars = [
            call("preprocessor", "decompose", mesh, keyframe_field(mesh, f), segment=max(i - 1, 0))
            for i, f in enumerate(keyframes)
        ]
        segments = []
        for s in range(nseg):
            n = kf[s + 1] - kf[s]
            f0, f1, p0, p1 = keyframes[s], keyframes[s + 1], polars[s], polars[s + 1]
            segments.append(_segment(call, mesh, s, f0, f1, p0, p1, n, kf[s], plan, sinks, clock,
                                     last=s == nseg - 1))
        _close(sinks, clock)
    return segments, call.times


def _close(sinks: Sequence[Any], clock: Clock) -> None:
    for sink in sinks:
        with clock(sink.label):
            sink.close()


def _stop(background: Any, usage: Any, exc: BaseException) -> None:
    """A failing run: stop the background factorisations after the one in progress and
    wait for it, so nothing runs on once the error is raised — except on an interrupt
    (Ctrl-C, a signal), which is not kept waiting: the daemon thread ends on its own
    after its factorisation (at 1M faces up to ~9 s)."""
    if background is None:
        return
    if isinstance(exc, (KeyboardInterrupt, Interrupted)):
        background.join(into=usage, cancel=True, timeout=0.0)
    else:
        background.join(into=usage, cancel=True)


def run_config(
    config: Any,
    *,
    pm: Any | None = None,
    progress: Progress | None = None,
    baseline: bool | None = None,
    mesh_factory: Callable[..., TriMesh] | None = None,
    output: str | Path | None = None,
    rawfield: bool | None = None,
    baseline_frames: bool | None = None,
    keep_frames: bool = True,
    frame_block: int | None = None,
    startup: dict[str, float] | None = None,
    prefetch: bool | None = None,
) -> Result:
    """Run a config end to end; with ``output``, write its files as the frames come.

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
        Replaces :func:`~polarinterp.run.assembly.build_mesh` (same arguments), e.g. a
        study's per-worker cache of prepared meshes (:mod:`polarinterp.study.cache`).
    output : str or Path, optional
        An existing (temporary) directory: the run *streams* — every frame goes to
        ``field.npz`` (and ``frames/*.rawfield``) as soon as it is final, the metrics are
        computed on the way, then ``baseline.npz``, ``singularities.json`` and
        ``report.json`` are written (:mod:`polarinterp.run.outputs`); no array of
        ``(n+1, |F|)`` is held. This is ``polarinterp run`` (inside
        :func:`~polarinterp.io.atomic.atomic_output_dir`). The result's frames are read
        back from that ``field.npz`` on demand. Without it the frames stay in memory
        (``keep_frames``) and :func:`~polarinterp.run.write_outputs` writes them.
    rawfield, baseline_frames : bool, optional
        With ``output``: also write them (default: the config's ``output`` options).
    keep_frames : bool, default True
        Without ``output``: keep the frames and the per-frame stage results in memory
        (``Result.angles``, ``Segment.psi_f`` …); ``False`` keeps the metrics only (a
        study), with the memory of a streamed run.
    frame_block : int, optional
        Frames per block of the per-frame stages (default
        :func:`~polarinterp.run.frame_pass.auto_block`: ~256 MiB of working memory).
    startup : dict, optional
        Seconds spent before this call that ``report.json`` should itemise (the CLI's
        process start and imports: ``timings.startup``, included in ``timings.total``).
    prefetch : bool, optional
        Build the mesh factorisations the stages declare on a second thread while the
        keyframes are designed (:mod:`polarinterp.run.prefetch`); default: when it pays
        (:func:`~polarinterp.run.prefetch.should_prefetch`). The results are the same.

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
    from polarinterp.config import ResolvedConfig, RunConfig, load_config, resolve
    from polarinterp.field.smoothest import DESIGN_FACTORS
    from polarinterp.mesh.factor_cache import budget_from_env
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run.assembly import assemble, build_mesh
    from polarinterp.run.frame_pass import auto_block
    from polarinterp.run.keyframes import load_keyframe
    from polarinterp.run.prefetch import Prefetch, should_prefetch
    from polarinterp.run.preflight import preflight_run

    budget_from_env()  # a bad POLARINTERP_FACTOR_BUDGET_MB: refused before any work
    t_start = time.perf_counter()
    setup: dict[str, float] = {}
    progress = progress or NullProgress()
    if pm is None:
        pm = get_plugin_manager()
        setup["plugins"] = time.perf_counter() - t_start
    t = time.perf_counter()
    if isinstance(config, (str, Path)):
        config = load_config(config)
    elif isinstance(config, Mapping):  # the YAML's data, from Python
        from polarinterp.config import parse_config

        config = parse_config(config, source="<mapping>")
    elif not isinstance(config, (ResolvedConfig, RunConfig)):
        raise InputError(f"run_config takes a config file, a mapping, a RunConfig or a "
                         f"ResolvedConfig, not {type(config).__name__}")  # fmt: skip
    resolved = config if isinstance(config, ResolvedConfig) else resolve(config, pm)
    setup["config"] = time.perf_counter() - t
    if resolved.pipeline == "polar" and resolved.missing_stages:
        raise InputError(
            "no implementation registered for stage(s): " + ", ".join(resolved.missing_stages)
        )
    out_dir = None if output is None else Path(output)
    if out_dir is not None and not out_dir.is_dir():
        raise InputError(f"{out_dir}: output directory does not exist")
    mode = "streamed" if out_dir is not None else ("memory" if keep_frames else "none")
    t = time.perf_counter()
    progress.message("backends")
    assembly = assemble(resolved.choices, pm)
    setup["backends"] = time.perf_counter() - t
    t = time.perf_counter()
    progress.message("mesh")
    background = None  # the stages' mesh factors, built while the keyframes are designed
    try:
        with recording(assembly.usage, "setup"):
            try:
                mesh = (mesh_factory or build_mesh)(resolved.mesh, pm,
                                                    assembly.backend("poisson"))  # fmt: skip
            except InputError as err:  # a built-in mesh's parameters: name the config's key
                if resolved.mesh.path is not None or not resolved.source:
                    raise
                raise in_context(err, f"{resolved.source}: mesh") from None
            block = int(frame_block) if frame_block else auto_block(mesh.n_faces)
            # interior vertex (polar), memory estimate vs available
            estimate = preflight_run(mesh, resolved, frames=mode, block=block)
            setup["mesh"] = time.perf_counter() - t
            t = time.perf_counter()
            if (resolved.pipeline == "polar" and assembly.mesh_factors and prefetch is not False
                    and should_prefetch(mesh, forced=bool(prefetch))):  # fmt: skip
                background = Prefetch(mesh, assembly.mesh_factors)
            setup["prefetch"] = time.perf_counter() - t
            t = time.perf_counter()
            progress.message("keyframes")
            keyframes = []
            for i, k in enumerate(resolved.keyframes):
                try:
                    f = load_keyframe(mesh, k, resolved.N, resolved.seed, f"keyframes[{i}]")
                except InputError as err:  # name the config file, too
                    raise in_context(err, str(resolved.source or "")) from None
                keyframes.append(f)
            mesh.factors.release(DESIGN_FACTORS)  # the design's factors: not needed again
        keyframe_frames = [k.frame_index for k in resolved.keyframes]
        setup["keyframes"] = time.perf_counter() - t
        n = keyframe_frames[-1]
        res = Result(
            mesh=mesh,
            N=resolved.N,
            times=np.arange(n + 1) / n,
            keyframe_frames=keyframe_frames,
            keyframes=keyframes,
            segments=[],
            resolved=resolved,
            choices=resolved.choices,
            setup_times=setup,
            run_id=uuid.uuid4().hex,
            usage=assembly.usage,
        )
        from polarinterp.run.streamed import finish_run, frame_sinks

        clock = Clock()
        for k, v in (startup or {}).items():
            clock.add(f"startup.{k}", v)
        want_baseline = resolved.output.baseline if baseline is None else baseline
        with frame_sinks(res, mode, out_dir, rawfield=rawfield, block=block) as fs:
            segments, stage_times = run_stages(
                mesh,
                keyframes,
                keyframe_frames,
                assembly,
                pm,
                pipeline=resolved.pipeline,
                context=StageContext(run_id=res.run_id, config=resolved.model_dump(mode="json")),
                progress=progress,
                sinks=fs.sinks,
                frames=fs.store,
                plan=fs.plan,
                clock=clock,
            )
            res.segments, res.stage_times = segments, stage_times
            if background is not None:
                with clock("runner.prefetch_join"):  # waits only for a declared factor not used
                    background.join(into=assembly.usage)
            finish_run(res, fs, clock, progress, estimate=estimate, baseline=want_baseline,
                       baseline_frames=baseline_frames, t_start=t_start)  # fmt: skip
    except BaseException as exc:
        _stop(background, assembly.usage, exc)
        raise
    return res
