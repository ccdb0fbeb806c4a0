"""The plain data of ``report.json``.

Keys (see ``docs/run.md``): ``polarinterp_version``, ``run_id``, ``fingerprint``,
``config`` (the resolved config), ``mesh`` (sizes and topology), ``N``, ``frames``,
``key_frames``, ``plugins`` (every stage implementation and backend chosen, with
provider distribution and version, options and the stage's backend), ``timings``
(``total``, ``setup`` steps, and per stage kind ``{name, seconds, calls}``),
``statuses`` (per segment, per stage: solver, status, objective, iterations …),
``metrics`` (:func:`polarinterp.pipeline.metrics.evaluate` of the output),
``baseline`` (:func:`polarinterp.pipeline.metrics.baseline_metrics` per segment, or
``null``), ``forced_generator_changes`` (``[{frame, cycle, amount}]``: generator index
changes no singularity crossing explains) and ``comparison`` (the headline numbers of
both side by side, with the continuity numbers ``spike_ratio``, ``total_variation``
and ``total_variation_lower_bound``).
Non-finite floats are written as ``null`` (strict JSON).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from polarinterp import __version__
from polarinterp.run.runner import RunResult

__all__ = ["build_report", "jsonable"]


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


def _continuity_comparison(
    metrics: dict[str, Any], baseline: list[dict[str, Any]] | None
) -> dict[str, dict[str, Any]]:
    """Spike ratio, total variation and its lower bound, polar beside linear."""
    from polarinterp.pipeline.metrics import spike_ratio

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


def build_report(res: RunResult) -> dict[str, Any]:
    """Everything ``report.json`` holds, as plain (strict-JSON) data.

    Parameters
    ----------
    res : RunResult

    Returns
    -------
    dict
    """
    r = res.resolved
    mesh = res.mesh
    stages = {}
    for kind, s in r.stages.items():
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
        }
    backends = {
        k: {
            "name": b.name,
            "options": b.options,
            "capabilities": b.capabilities,
            "provider": _provider(b.provider),
        }
        for k, b in r.backends.items()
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
        "run_id": res.run_id,
        "fingerprint": r.fingerprint(),
        "pipeline": r.pipeline,
        "config": r.model_dump(mode="json"),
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
        "key_frames": res.key_frames,
        "plugins": {
            "stages": stages,
            "backends": backends,
            "providers": [p.model_dump(mode="json") for p in r.plugins],
        },
        "timings": {
            "total": res.wall_time,
            "setup": dict(res.setup_times),
            "stages": {k: dict(v) for k, v in res.stage_times.items()},
        },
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
        "forced_generator_changes": list(metrics.get("forced_generator_changes", [])),
        "comparison": comparison,
    }
    return jsonable(report)
