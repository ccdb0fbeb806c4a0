"""The plain data of ``report.json``.

Keys (see ``docs/run.md``): ``polarinterp_version``, ``run_id``, ``fingerprint``,
``config`` (the resolved config), ``mesh`` (sizes and topology), ``N``, ``frames``,
``key_frames``, ``plugins`` (every stage implementation and backend chosen, with
provider distribution and version, options and the stage's backend), ``timings``
(``total``, ``setup`` steps, and per stage kind ``{name, seconds, calls}``),
``statuses`` (per segment, per stage: solver, status, objective, iterations …),
``metrics`` (:func:`polarinterp.pipeline.metrics.evaluate` of the output),
``baseline`` (:func:`polarinterp.pipeline.metrics.baseline_metrics` per segment, or
``null``), ``comparison`` (the headline numbers of both side by side) and ``warnings``
(:func:`run_warnings`: every stage whose solver ended inaccurate or at a limit, one
sentence each; ``polarinterp run`` prints the same lines).
Non-finite floats are written as ``null`` (strict JSON).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from polarinterp import __version__
from polarinterp.run.runner import RunResult

__all__ = ["build_report", "jsonable", "run_warnings"]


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


def run_warnings(res: RunResult) -> list[str]:
    """One sentence per stage call whose solver status is not ``optimal``.

    A stage that returns at all accepted its solver's answer (a meaningless one fails the
    stage, :func:`polarinterp.solvers.status.check_relaxation`); an inaccurate or
    limited one is still reported here, so it never passes silently.
    """
    out: list[str] = []
    for i, seg in enumerate(res.segments):
        for kind, st in seg.statuses.items():
            if not isinstance(st, dict) or "status" not in st:
                continue
            status = str(st["status"])
            if status == "optimal":
                continue
            stage = res.resolved.stages.get(kind)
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
        "comparison": comparison,
        "warnings": run_warnings(res),
    }
    return jsonable(report)
