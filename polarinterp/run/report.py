"""The plain data of ``report.json``.

Keys (see ``docs/run.md``): ``polarinterp_version``, ``run_id``, ``fingerprint``,
``config`` (the resolved config; ``null``, with the fingerprint, for a result of the
Python API, which has no config: its choices are still under ``plugins``), ``mesh``
(sizes and topology), ``N``, ``frames``, ``keyframe_frames``, ``plugins`` (every stage
implementation and backend chosen, with provider distribution and version, options, the
stage's backend and ``uses``: the backends it actually called, with the count of each
call, :mod:`polarinterp.usage`; calls outside any stage under ``other_uses``),
``timings`` (:func:`timings_dict`: ``total``, ``startup``, ``setup`` steps, per stage kind
``{name, seconds, calls}``, the runner's own steps, the output files and what is
``unaccounted``), ``memory`` (``Result.memory``:
:func:`polarinterp.run.memory.memory_report`, peak resident memory and the largest
arrays; a dict other parts of a run add keys to), ``statuses`` (per segment, per stage
kind: solver, status, objective, iterations …; :func:`stage_statuses`), ``metrics``
(:func:`polarinterp.run.metrics.evaluate` of the output), ``baseline``
(:func:`polarinterp.run.metrics.baseline_metrics` per segment, or ``null``),
``forced_generator_changes`` (``[{frame, cycle, amount}]``: generator index changes no
singularity crossing explains, ``docs/continuity.md``), ``comparison`` (the headline
numbers of both side by side, with the continuity numbers ``spike_ratio``,
``total_variation`` and ``total_variation_lower_bound``) and ``warnings``
(:func:`run_warnings`: every stage whose solver ended inaccurate or at a limit, and an
interpolant that is not continuous in time, one sentence each; ``polarinterp run``
prints the same lines). Non-finite floats are written as ``null`` (strict JSON).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from polarinterp import __version__
from polarinterp.run.result import Result
from polarinterp.threads import blas_threads

__all__ = ["build_report", "jsonable", "run_warnings", "stage_statuses", "timings_dict"]


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays converted and NaN/inf replaced by ``None``."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def _provider(p: Any) -> dict[str, Any]:
    return p.model_dump(mode="json") if p is not None else None  # type: ignore[return-value]


#: Statuses of a stage result that ``run`` reports as warnings: the solver stopped early
#: (inaccurate, iteration or time limit) or failed. ``feasible`` (a heuristic's answer, or an
#: exact method that could not certify its optimum) is recorded in ``statuses`` only.
_WARN_STATUSES = frozenset({"optimal_inaccurate", "iteration_limit", "time_limit", "error"})


def run_warnings(res: Result) -> list[str]:
    """One sentence per stage call whose solver stopped early (:data:`_WARN_STATUSES`), and
    one when the interpolant's spike ratio exceeds :data:`polarinterp.run.metrics.SPIKE_WARNING`,
    and one when some frames show other singularities than prescribed
    (:func:`polarinterp.run.metrics.mismatch_warning`).

    A stage that returns at all accepted its solver's answer (a meaningless one fails the
    stage, :func:`polarinterp.status.check_relaxation`); an inaccurate or
    limited one is still reported here, so it never passes silently. So is a sequence
    that pops (:func:`polarinterp.run.metrics.spike_warning`, from ``res.metrics``).
    """
    from polarinterp.run.metrics import mismatch_warning, spike_warning

    out: list[str] = []
    for i, seg in enumerate(res.segments):
        for kind, st in seg.statuses.items():
            if not isinstance(st, dict) or "status" not in st:
                continue
            status = str(st["status"])
            if status not in _WARN_STATUSES:  # optimal, or feasible by design (heuristics)
                continue
            stage = res.choices.stages.get(kind) if res.choices is not None else None
            name = f" '{stage.name}'" if stage is not None else ""
            solver = f", solver {st['solver']}" if st.get("solver") else ""
            gap = st.get("relaxation_gap")
            extra = (
                f"; relaxation gap {gap:.3g}"
                if isinstance(gap, float) and math.isfinite(gap)
                else ""
            )
            out.append(
                f"segment {i} (frames {seg.first}-{seg.last}): {kind}{name} ended with solver "
                f"status '{status}'{solver}{extra}; its result is used but not proven optimal"
            )
    pipeline = res.resolved.pipeline if res.resolved is not None else "polar"
    spike = spike_warning(res.metrics, pipeline)
    if spike is not None:
        out.append(spike)
    detail = res.choices.stages.get("detail_interpolator") if res.choices is not None else None
    legalize = detail.options.get("legalize") if detail is not None else None
    mismatch = mismatch_warning(res.metrics, legalize if isinstance(legalize, bool) else None)
    if mismatch is not None:
        out.append(mismatch)
    return out


def _continuity_comparison(
    metrics: dict[str, Any], baseline: list[dict[str, Any]] | None
) -> dict[str, dict[str, Any]]:
    """Spike ratio, total variation and its lower bound, polar beside linear."""
    from polarinterp.run.metrics import spike_ratio

    keys = ("spike_ratio", "total_variation", "total_variation_lower_bound")
    out: dict[str, dict[str, Any]] = {k: {"polar": metrics.get(k)} for k in keys}
    if baseline:
        steps = [x for b in baseline for x in b.get("per_step_mean", [])]
        out["spike_ratio"]["linear"] = spike_ratio(steps)[0]
        out["total_variation"]["linear"] = float(sum(steps))
        out["total_variation_lower_bound"]["linear"] = float(
            sum(b.get("total_variation_lower_bound", 0.0) for b in baseline)
        )
    return out


def build_report(res: Result) -> dict[str, Any]:
    """Everything ``report.json`` holds, as plain (strict-JSON) data.

    Parameters
    ----------
    res : Result

    Returns
    -------
    dict
    """
    r = res.resolved
    choices = res.choices if res.choices is not None else r.choices
    mesh = res.mesh
    usage = res.usage.as_dict() if res.usage is not None else {}
    stages = {}
    for kind, s in choices.stages.items():
        stages[kind] = {
            "name": s.name,
            "provider": _provider(s.provider),
            "options": s.options,
            "backend": None
            if s.backend is None
            else {
                "kind": s.backend.kind,
                "name": s.backend.name,
                "options": s.backend.options,
                "provider": _provider(s.backend.provider),
            },
            "used": kind in res.stage_times,
            "uses": usage.get(kind, []),
        }
    backends = {
        k: {
            "name": b.name,
            "options": b.options,
            "capabilities": b.capabilities,
            "provider": _provider(b.provider),
        }
        for k, b in choices.backends.items()
    }
    metrics = dict(res.metrics)
    comparison: dict[str, Any] = {
        "mean_angle_change": {"polar": metrics.get("mean_angle_change")},
        "max_angle_change": {"polar": metrics.get("max_angle_change")},
        "singularities_match": {"polar": metrics.get("singularities_match")},
    }
    if res.baseline:
        n = sum(b["last_frame"] - b["first_frame"] for b in res.baseline)
        comparison["mean_angle_change"]["linear"] = sum(
            b["mean_angle_change"] * (b["last_frame"] - b["first_frame"]) for b in res.baseline
        ) / max(n, 1)
        comparison["max_angle_change"]["linear"] = max(b["max_angle_change"] for b in res.baseline)
        comparison["topology_changes"] = {
            "linear": sorted(
                {b["first_frame"] + k for b in res.baseline for k in b["topology_changes"]}
            )
        }
        comparison["zero_faces"] = {"linear": sum(b["zero_faces"] for b in res.baseline)}
    comparison.update(_continuity_comparison(metrics, res.baseline))
    report = {
        "polarinterp_version": __version__,
        "blas_threads": blas_threads(),
        "run_id": res.run_id,
        "fingerprint": r.fingerprint() if r is not None else None,
        "pipeline": r.pipeline if r is not None else "polar",
        "config": r.model_dump(mode="json") if r is not None else None,
        "mesh": {
            "source": mesh.source,
            "n_vertices": mesh.n_vertices,
            "n_faces": mesh.n_faces,
            "n_edges": mesh.n_edges,
            "chi": mesh.chi,
            "genus": mesh.genus,
            "n_boundary_loops": mesh.n_boundary_loops,
        },
        "N": res.N,
        "frames": res.n_frames - 1,
        "keyframe_frames": res.keyframe_frames,
        "plugins": {
            "stages": stages,
            "backends": backends,
            "providers": [p.model_dump(mode="json") for p in choices.plugins],
            "other_uses": {k: v for k, v in usage.items() if k not in choices.stages},
        },
        "timings": timings_dict(res),
        "memory": dict(res.memory),
        "statuses": [
            dict(
                seg.statuses,
                first_frame=seg.first,
                last_frame=seg.last,
                reproduction_error=seg.reproduction_error,
            )
            for seg in res.segments
        ],
        "metrics": metrics,
        "baseline": res.baseline,
        "forced_generator_changes": res.forced_generator_changes,
        "comparison": comparison,
        "warnings": run_warnings(res),
    }
    return jsonable(report)


def timings_dict(res: Result) -> dict[str, Any]:
    """``report.json``'s ``timings``: every part of the run's wall time, itemised.

    ``total`` (seconds: the run, plus the start-up before it when the CLI measured it),
    ``startup`` (``process``: interpreter start to the CLI's command; ``imports``: the
    run machinery's imports), ``setup`` (``backends``, ``mesh``, ``keyframes``,
    ``metrics``, ``baseline``), ``stages`` (per stage kind ``{name, seconds, calls}``),
    ``runner`` (the runner's own work between stages: ``geodesic_preparation``,
    ``matching_problem`` — the sites' distance fields —, ``crossings``, ``connection``,
    ``offsets``, ``power_forms``, ``frames``, ``statuses``, …), ``output`` (each file
    written: ``field.npz``, ``rawfield``, ``baseline.npz``, ``singularities.json``,
    ``report.json``), and ``unaccounted``: ``total`` minus all of these (what no entry
    measured; a few percent at most).
    """
    steps = res.step_times

    def group(prefix: str) -> dict[str, float]:
        p = prefix + "."
        return {k[len(p) :]: float(v) for k, v in steps.items() if k.startswith(p)}

    startup, runner, output = group("startup"), group("runner"), group("output")
    setup = {k: float(v) for k, v in res.setup_times.items()}
    stages = {k: dict(v) for k, v in res.stage_times.items()}
    total = float(res.wall_time) + sum(startup.values())
    accounted = (
        sum(startup.values()) + sum(setup.values()) + sum(runner.values())
        + sum(output.values()) + sum(float(v["seconds"]) for v in stages.values())
    )  # fmt: skip
    return {
        "total": total,
        "startup": startup,
        "setup": setup,
        "stages": stages,
        "runner": runner,
        "output": output,
        "unaccounted": total - accounted,
    }


def stage_statuses(
    mt: Any,
    sched: Any,
    pot: Any,
    gen: Any,
    det: Any,
    rec: Any,
    sync: Any,
    first: int,
    crossings: np.ndarray | None = None,
) -> dict[str, Any]:
    """Per stage: solver, status, objective, iterations … (``report.json`` ``statuses``).

    With the segment's cumulative generator ``crossings`` ``(n+1, 2g)``,
    ``generator_solver`` also has ``crossings`` (how many unit crossings of generator
    cycles) and ``forced_changes``: every change of ``gen.indices − crossings``
    (:func:`polarinterp.numerics.crossings.forced_changes`, global frames), whatever
    the solver.
    """
    from polarinterp.numerics.crossings import forced_changes
    from polarinterp.stages.matcher import INTEGRAL_TOL

    I_gen = np.asarray(gen.indices, dtype=np.int64)
    C = np.zeros_like(I_gen) if crossings is None else np.asarray(crossings, dtype=np.int64)
    forced = [] if crossings is None else forced_changes(I_gen, C, first_frame=first)

    out: dict[str, Any] = {
        "matcher": {
            "solver": mt.solver,
            "status": str(mt.status),
            "objective": float(mt.objective),
            "max_fractionality": float(mt.max_fractionality),
            "integral": bool(mt.max_fractionality <= INTEGRAL_TOL),
        },
        "splatter": {
            "paths": len(sched.paths),
            "path_vertices": int(sum(len(p) for p in sched.paths)),
            # paths beyond the plan entries' (one each, or one per lane): the handle
            # pairs' half-loops; the plan entries' beyond one each: their lanes
            "pair_paths": max(len(sched.paths) - _plan_paths(sched, mt), 0),
            "lane_paths": max(_plan_paths(sched, mt) - int(np.count_nonzero(mt.plan)), 0),
            "pace": getattr(sched, "pace", None),  # what the units covered evenly
        },
        "boundary_optimizer": {
            "status": str(pot.status),
            "objective": float(pot.objective),
            "iterations": int(pot.iterations),
            "residual": float(pot.residual),
        },
        "generator_solver": {
            "status": str(getattr(gen, "status", "feasible")),
            "objective": float(gen.objective),
            "relaxed_objective": float(gen.relaxed_objective),
            "crossings": int(np.abs(np.diff(C, axis=0)).sum()),
            "forced_changes": forced,
        },
        "detail_interpolator": {
            "status": str(det.status),
            "objective": float(det.objective),
            "iterations": int(det.iterations),
        },
        "reconstructor": {"residual": float(np.max(rec.residual, initial=0.0))},
        "synchronizer": {
            "solver": sync.solver,
            "status": str(sync.status),
            "objective": float(sync.objective),
            "relaxation_gap": float(sync.relaxation_gap),
        },
    }
    legal = getattr(det, "legalization", None)
    if legal is not None:  # frame numbers of the whole run
        out["detail_interpolator"]["legalization"] = {
            **legal,
            "corrected_frames": [first + int(k) for k in legal.get("corrected_frames", [])],
            "failed_frames": [first + int(k) for k in legal.get("failed_frames", [])],
        }
        if "sub_edge_dropped" in legal:
            out["detail_interpolator"]["legalization"]["sub_edge_dropped"] = [
                first + int(k) for k in legal["sub_edge_dropped"]
            ]
    return out


def _plan_paths(sched: Any, matching: Any) -> int:
    """How many of the schedule's paths are the plan entries' (one each unless lanes)."""
    k = getattr(sched, "plan_paths", None)
    return int(np.count_nonzero(matching.plan)) if k is None else int(k)
