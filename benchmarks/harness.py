"""Timing harness shared by the benchmark scripts: one case, stage by stage.

:func:`make_case` resolves a config's ``stages`` / ``backends`` (the same resolve →
assemble path as ``polarinterp run``) for a :class:`~cases.CaseSpec`; :func:`run_once`
runs it on a fresh mesh (so operators, factorisations and the geodesic preparation are
paid each time) through :func:`polarinterp.run.run_stages`, with per-stage wall times
from a ``polarinterp_after_stage`` observer plugin and the geodesic queries timed on their
own (the paper's *Geodesic* column); :func:`bench_case` is a warm-up plus the median of
repeats.
"""

from __future__ import annotations

import resource
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from cases import ROOT, CaseSpec, load_mesh_arrays, make_keyframes

from polarinterp.hookspecs import hookimpl

__all__ = [
    "CONFIGS",
    "OUR_COLUMNS",
    "PAPER_COLUMNS",
    "STAGES",
    "Case",
    "StageTimer",
    "bench_case",
    "check_result",
    "make_case",
    "run_once",
]

CONFIGS = {"paper": ROOT / "configs" / "paper.yaml", "fast": ROOT / "configs" / "fast.yaml"}
PAPER_COLUMNS = [
    "Preprocess", "Geodesic", "Matching", "Splat", "K_v optim", "Generator", "Detail", "Recon",
]  # fmt: skip
STAGES = [
    "preprocessor", "matcher", "splatter", "boundary_optimizer", "generator_solver",
    "detail_interpolator", "reconstructor", "synchronizer", "magnitude_interpolator",
]  # fmt: skip
OUR_COLUMNS = [*PAPER_COLUMNS, "Sync", "Magnitudes", "Glue"]


@dataclass
class Case:
    """A prepared benchmark case: arrays, keyframes and the config's stages."""

    spec: CaseSpec
    config: str
    n: int
    V: np.ndarray
    F: np.ndarray
    keyframes: list[Any]
    assembly: Any
    poisson: Any
    geodesic: Any
    pm: Any
    observer: Any
    stage_names: dict[str, str] = field(default_factory=dict)
    backends: dict[str, str] = field(default_factory=dict)


class StageTimer:
    """Observer plugin (``polarinterp_before_stage`` / ``_after_stage``): seconds per stage."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.current: str | None = None

    def reset(self) -> None:
        self.seconds, self.current = {}, None

    @hookimpl
    def polarinterp_before_stage(self, stage: str, name: str, context: Any) -> None:
        self.current = stage

    @hookimpl
    def polarinterp_after_stage(
        self, stage: str, name: str, context: Any, result: object, seconds: float
    ) -> None:
        self.seconds[stage] = self.seconds.get(stage, 0.0) + seconds
        self.current = None


class _TimedGeodesic:
    """Wraps a prepared geodesic oracle; query time is booked to the running stage."""

    def __init__(self, inner: Any, clock: dict[str, float], timer: StageTimer) -> None:
        self._inner, self._clock, self._timer = inner, clock, timer

    def _book(self, t: float) -> None:
        where = self._timer.current or "glue"
        self._clock[where] = self._clock.get(where, 0.0) + time.perf_counter() - t

    def distances(self, sources: Any) -> Any:
        t = time.perf_counter()
        try:
            return self._inner.distances(sources)
        finally:
            self._book(t)

    def path(self, a: int, b: int) -> Any:
        t = time.perf_counter()
        try:
            return self._inner.path(a, b)
        finally:
            self._book(t)

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._inner, name)
        if name not in ("path_from_field", "distance_fields") or not callable(attr):
            return attr

        def timed(*args: Any, **kw: Any) -> Any:  # paths on cached fields, batched fields
            t = time.perf_counter()
            try:
                return attr(*args, **kw)
            finally:
                self._book(t)

        return timed


def make_case(
    spec: CaseSpec,
    config: str | Path,
    n: int,
    *,
    keyframes: list[Any] | None = None,
    arrays: tuple[np.ndarray, np.ndarray] | None = None,
) -> Case:
    """Resolve ``config``'s stage and backend choices, load the mesh, design keyframes.

    Only the config's ``stages`` and ``backends`` are used; mesh, N, frames and
    keyframes come from ``spec`` and ``n`` (or ``keyframes`` / ``arrays`` = ``(V, F)``
    when given: then no mesh operators are built here).
    """
    import yaml

    from polarinterp.config import resolve_choices
    from polarinterp.mesh import TriMesh
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run import assemble

    path = CONFIGS.get(str(config), Path(config))
    data = yaml.safe_load(Path(path).read_text())
    pm = get_plugin_manager()
    observer = StageTimer()
    pm.register(observer, name=f"fig16-timer-{id(observer)}")
    choices = resolve_choices(
        data.get("stages", {}), data.get("backends", {}), pm, source=str(path)
    )
    assembly = assemble(choices, pm)
    poisson = assembly.backend("poisson")
    geo = assembly.stages["splatter"].backends.get("geodesic")
    V, F = arrays if arrays is not None else load_mesh_arrays(spec.mesh)
    if keyframes is None:
        mesh = TriMesh(V, F, source=spec.mesh, poisson=poisson)
        V, F, keys = mesh.V, mesh.F, make_keyframes(mesh, spec)
        del mesh
    else:
        V, F, keys = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64), keyframes
    names = {k: s.name for k, s in choices.stages.items()}
    for k, s in choices.stages.items():
        if s.backend is not None:
            names[k] += f" ({s.backend.name})"
    return Case(
        spec=spec, config=str(config), n=n, V=V, F=F, keyframes=keys, assembly=assembly,
        poisson=poisson, geodesic=geo, pm=pm, observer=observer, stage_names=names,
        backends={k: b.name for k, b in choices.backends.items()},
    )  # fmt: skip


def run_once(case: Case) -> dict[str, Any]:
    """One timed run on a fresh mesh; seconds per paper column and per stage."""
    from polarinterp.mesh import TriMesh
    from polarinterp.numerics.geodesics import site_geodesics
    from polarinterp.run import run_stages

    obs = case.observer
    obs.reset()
    t_start = time.perf_counter()
    mesh = TriMesh(case.V, case.F, source=case.spec.mesh, validate=False, poisson=case.poisson)
    _ = mesh.topology, mesh.face_bases, mesh.transport, mesh.angle_defect, mesh.star1
    _ = mesh.laplacian_factor, mesh.generators, mesh.harmonic, mesh.dual_tree
    t_ops = time.perf_counter() - t_start
    t = time.perf_counter()
    sg = site_geodesics(mesh, case.geodesic)
    sg.prepare()  # backend preparation (cached on the mesh)
    t_prep = time.perf_counter() - t
    clock: dict[str, float] = {}
    if sg.paths is sg.oracle:
        sg.oracle = sg.paths = _TimedGeodesic(sg.oracle, clock, obs)
    else:
        sg.oracle = _TimedGeodesic(sg.oracle, clock, obs)
        sg.paths = _TimedGeodesic(sg.paths, clock, obs)
    t = time.perf_counter()
    segments, stage_times = run_stages(mesh, case.keyframes, [0, case.n], case.assembly, case.pm)
    t_stages = time.perf_counter() - t
    total = time.perf_counter() - t_start
    st = {k: obs.seconds.get(k, 0.0) for k in STAGES}
    for k in STAGES:  # the observer and the runner's own accounting agree
        assert abs(st[k] - stage_times.get(k, {}).get("seconds", 0.0)) < 1e-3, k
    geo_in = {k: v for k, v in clock.items() if k != "glue"}
    if set(geo_in) - {"splatter"}:
        raise RuntimeError(f"geodesic queries inside unexpected stages: {sorted(geo_in)}")
    geo_splat = geo_in.get("splatter", 0.0)
    geo_glue = clock.get("glue", 0.0)
    cols = {
        "Preprocess": t_ops + st["preprocessor"],
        "Geodesic": t_prep + geo_glue + geo_splat,
        "Matching": st["matcher"],
        "Splat": st["splatter"] - geo_splat,
        "K_v optim": st["boundary_optimizer"],
        "Generator": st["generator_solver"],
        "Detail": st["detail_interpolator"],
        "Recon": st["reconstructor"],
        "Sync": st["synchronizer"],
        "Magnitudes": st["magnitude_interpolator"],
        "Glue": t_stages - sum(st.values()) - geo_glue,
    }
    return {
        "cols": cols, "stages": st, "ops": t_ops, "decompose": st["preprocessor"],
        "geo_prep": t_prep, "geo_glue": geo_glue, "geo_splat": geo_splat, "total": total,
        "segments": segments, "mesh": mesh,
    }  # fmt: skip


def check_result(case: Case, res: dict[str, Any]) -> dict[str, Any]:
    """Quality sanity check of one run (not timed): prescribed = recomputed indices."""
    from polarinterp.run import Result, evaluate

    seg = res["segments"][0]
    n = case.n
    result = Result(
        mesh=res["mesh"], N=case.spec.N, times=np.arange(n + 1) / n, keyframe_frames=[0, n],
        keyframes=case.keyframes, segments=res["segments"],
    )  # fmt: skip
    m = evaluate(result)
    return {
        "singularities_match": bool(m["singularities_match"]),
        "mismatched_frames": len(m.get("mismatched_frames", []) or []),
        "transfers": len(seg.transfers()),
        "singular_vertices_0": int(np.count_nonzero(seg.vertex_indices[0])),
        "singular_vertices_n": int(np.count_nonzero(seg.vertex_indices[-1])),
    }


def peak_rss_mib() -> float:
    """Peak resident set of this process (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_case(spec: CaseSpec, config: str, n: int, repeats: int, check: bool) -> dict:
    """Warm-up + ``repeats`` timed runs in this process; medians per column."""
    t = time.perf_counter()
    case = make_case(spec, config, n)
    t_setup = time.perf_counter() - t
    warm = run_once(case)
    quality = check_result(case, warm) if check else {}
    del warm
    runs = [run_once(case) for _ in range(repeats)]
    cols = {c: statistics.median(r["cols"][c] for r in runs) for c in OUR_COLUMNS}
    detail = {
        k: statistics.median(r[k] for r in runs)
        for k in ("ops", "decompose", "geo_prep", "geo_glue", "geo_splat", "total")
    }
    mesh = runs[0]["mesh"]
    return {
        "name": spec.name, "config": config, "n": n, "repeats": repeats,
        "V": mesh.n_vertices, "F": mesh.n_faces, "genus": mesh.genus,
        "loops": mesh.n_boundary_loops, "VB": int(sum(len(b) for b in mesh.boundary_loops)),
        "N": spec.N, "note": spec.note, "stages": case.stage_names, "backends": case.backends,
        "cols": cols, "detail": detail, "totals": [r["total"] for r in runs],
        "setup_s": t_setup, "quality": quality, "peak_rss_mib": peak_rss_mib(),
    }  # fmt: skip
