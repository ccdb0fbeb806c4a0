"""Benchmark: the paper's Figure 16 per-stage timings on the shared meshes (issue 5).

For every mesh of ``../shared/meshes`` (skipped with a message when absent) and for the
stage choices of ``configs/paper.yaml`` and ``configs/fast.yaml``: two keyframes with
singular structures like the paper's, ``n = 50`` frames, one **subprocess per
(mesh × config)**, a warm-up run and the median of ``--repeats`` (default 3) timed runs.
Every run builds a fresh :class:`~polarinterp.mesh.TriMesh` (so operators, their
factorisations and the geodesic preparation are paid each time) and calls the stages
through the stage-driven runner :func:`polarinterp.run.runner.run_stages`; per-stage wall
times come from a ``polarinterp_after_stage`` observer plugin.

The runner computes the matching costs (site distance fields) in its glue, and the
splatter traces its paths inside the ``splatter`` stage; to give the paper's
*Geodesic* column its own number, the per-mesh :class:`SiteGeodesics` is wrapped in
timers (``distances`` and ``path`` calls) and its preparation timed on its own, and that
time is subtracted from the splatter's. Columns (paper → ours):

* Preprocess → mesh operators (topology, ``Δ0`` factorisation, generators, harmonic
  basis, dual tree) + the ``preprocessor`` stage (decomposition of both keyframes);
* Geodesic → backend preparation + distance fields + vertex paths;
* Matching (§5) → ``matcher``; Splat (§6) → ``splatter`` minus its geodesic calls;
* K_v optim (§6) → ``boundary_optimizer`` (on closed meshes: the Poisson solve of ψ_v);
* Generator (§7) → ``generator_solver``; Detail (§8) → ``detail_interpolator``;
* Recon (§9) → ``reconstructor``; plus Sync (eq. 9, ``synchronizer``), magnitudes and
  the runner's glue between stages (``θ_exact``, smooth connections, power forms).

Usage::

    python benchmarks/fig16.py                 # all shared meshes × {paper, fast}, n = 50
    python benchmarks/fig16.py --quick         # two small meshes, n = 10 (< 1 minute)
    python benchmarks/fig16.py --meshes lion,beetle --configs fast --repeats 5
    python benchmarks/fig16.py --keyframes-only   # only build + verify the keyframes

Writes ``benchmarks/results/fig16.md`` (``--quick``: ``/tmp/fig16-quick.md`` unless
``--out``). Raw per-case JSON lines go to ``--json`` (default ``/tmp/fig16.jsonl``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.hookspecs import hookimpl

ROOT = Path(__file__).resolve().parents[1]
SHARED = (
    Path(os.environ["POLARINTERP_SHARED"]) / "meshes"
    if os.environ.get("POLARINTERP_SHARED")
    else ROOT.parent / "shared" / "meshes"
)
CONFIGS = {"paper": ROOT / "configs" / "paper.yaml", "fast": ROOT / "configs" / "fast.yaml"}

# The paper's Fig. 16 (seconds; MATLAB + MOSEK, 4 GHz i7, 2015 iMac): |V|, |F|, g, |V_B|,
# |B| and the eight stage columns.
PAPER_COLUMNS = [
    "Preprocess", "Geodesic", "Matching", "Splat", "K_v optim", "Generator", "Detail", "Recon",
]  # fmt: skip
PAPER: dict[str, dict[str, Any]] = {
    "beetle": {"V": 17908, "F": 34728, "t": [0.92, 103.02, 2.20, 0.43, 367.07, 0.01, 16.61, 14.72]},
    "lion": {"V": 8356, "F": 16674, "t": [0.38, 2.88, 2.54, 0.07, 0.90, 0.00, 2.86, 3.57]},
    "bumpy": {"V": 5724, "F": 11444, "t": [0.25, 10.81, 1.99, 0.18, 0.06, 0.01, 4.78, 5.09]},
    "flatmesh": {"V": 3759, "F": 7292, "t": [0.15, 2.23, 1.91, 0.04, 23.57, 0.01, 2.25, 2.96]},
    "torus": {"V": 20494, "F": 40988, "t": [0.83, 19.75, 2.10, 0.27, 0.10, 1.09, 6.99, 6.70]},
    "igea": {"V": 25282, "F": 50560, "t": [1.28, 16.82, 2.53, 1.11, 0.15, 0.01, 10.61, 10.14]},
    "duck": {"V": 901, "F": 1798, "t": [0.06, 4.70, 2.50, 0.11, 0.02, 0.01, 0.56, 1.58]},
    "moomoo": {"V": 1045, "F": 2086, "t": [0.06, 4.08, 1.91, 0.10, 0.02, 0.01, 0.58, 1.58]},
    "chinese_lion": {"V": 25194, "F": 50384,
                     "t": [1.21, 279.13, 2.65, 4.30, 0.15, 0.01, 10.55, 10.10]},
    "annulus": {"V": 20800, "F": 40960, "t": [0.89, 2.45, 1.93, 0.08, 26.05, 0.01, 6.27, 6.30]},
    "lilium": {"V": 3389, "F": 6590, "t": [0.17, 1.31, 2.70, 0.04, 12.37, 0.01, 2.37, 3.17]},
    "hole3": {"V": 5884, "F": 11776, "t": [0.27, 10.85, 1.84, 0.15, 0.05, 1.44, 5.23, 5.43]},
    "sphere": {"V": 642, "F": 1280, "t": [0.05, 1.44, 1.82, 0.09, 0.02, 0.00, 0.18, 1.14]},
}  # fmt: skip
STAGES = [
    "preprocessor", "matcher", "splatter", "boundary_optimizer", "generator_solver",
    "detail_interpolator", "reconstructor", "synchronizer", "magnitude_interpolator",
]  # fmt: skip
OUR_COLUMNS = [*PAPER_COLUMNS, "Sync", "Magnitudes", "Glue"]


# -- cases -----------------------------------------------------------------------------------
@dataclass
class CaseSpec:
    """A mesh and two keyframe recipes.

    ``mesh`` is a file path or a built-in spec (``icosphere:5``). A keyframe recipe is
    ``{"rawfield": path}``, ``{"smoothest": True}`` or
    ``{"auto": [(count, index), ...]}`` (singularities of those integer index
    numerators, placed by farthest-point sampling on interior vertices away from the
    boundary; keyframe 0 and 1 take alternate samples so they never coincide), with
    optional ``"boundary"`` (loop indices; default: chosen by the design).
    """

    name: str
    mesh: str
    N: int
    key0: dict[str, Any]
    key1: dict[str, Any]
    note: str = ""


def shared_cases(shared: Path = SHARED) -> list[CaseSpec]:
    """The Fig. 16 meshes of ``shared`` (files that are missing are left out)."""
    s = shared
    plus8 = {"auto": [(8, 1)]}  # eight +1/4: a smooth-looking cross field on a sphere
    specs = [
        CaseSpec("beetle", str(s / "beetle.off"), 4, {"auto": [(6, 1)]}, {"auto": [(3, -1)]},
                 "6 × +1/4 → 3 × −1/4 elsewhere; the 11 loops take the rest (merge/split)"),
        CaseSpec("lion", str(s / "lion.off"), 4, {"auto": [(3, 1)]}, {"auto": [(3, -1)]},
                 "3 × +1/4 → 3 × −1/4: index exchanged with the loop (Fig. 13 style)"),
        CaseSpec("bumpy", str(s / "bumpy.off"), 4, {"rawfield": str(s / "bumpy.rawfield")},
                 plus8, "Directional's 4-RoSy → 8 × +1/4 designed"),
        CaseSpec("flatmesh", str(s / "flatmesh.off"), 4, {"auto": [(4, 1)]},
                 {"auto": [(2, -1)]}, "4 × +1/4 → 2 × −1/4; the 5 loops take the rest"),
        CaseSpec("torus", str(s / "torus.obj"), 4, {"auto": [(2, 1), (2, -1)]},
                 {"smoothest": True}, "two ±1/4 pairs → smoothest (pair annihilation)"),
        CaseSpec("igea", str(s / "igea.obj"), 4, {"auto": [(10, 1), (2, -1)]},
                 {"smoothest": True}, "10 × +1/4, 2 × −1/4 → smoothest"),
        CaseSpec("duck", str(s / "duck.obj"), 4, {"auto": [(3, 1)]}, {"auto": [(1, -1)]},
                 "3 × +1/4 → 1 × −1/4; the loop takes the rest"),
        CaseSpec("moomoo", str(s / "moomoo.off"), 4, plus8, {"auto": [(9, 1), (1, -1)]},
                 "8 × +1/4 → 9 × +1/4, 1 × −1/4 designed"),
        CaseSpec("chinese_lion", str(s / "chinese_lion.obj"), 4, {"auto": [(10, 1), (2, -1)]},
                 {"smoothest": True}, "10 × +1/4, 2 × −1/4 → smoothest"),
        CaseSpec("annulus", str(s / "annulus.obj"), 4, {"auto": [(2, 1)]}, {"auto": [(2, -1)]},
                 "2 × +1/4 → 2 × −1/4: merge into / split from the loops (Fig. 12)"),
        CaseSpec("lilium", str(s / "lilium.obj"), 4, {"rawfield": str(s / "lilium.rawfield")},
                 {"auto": []}, "Directional's 4-RoSy → no interior singularity (Fig. 13)"),
        CaseSpec("hole3", str(s / "hole3.off"), 1, {"auto": [(4, -1)]}, {"auto": [(4, -1)]},
                 "N = 1, 4 × −1 → 4 × −1 elsewhere (genus 3: generators active)"),
        CaseSpec("sphere", str(s / "sphere.obj"), 4, plus8, {"smoothest": True},
                 "8 × +1/4 → smoothest"),
        CaseSpec("rockerarm", str(s / "rockerarm.obj"), 1,
                 {"rawfield": str(s / "rockerarm.rawfield")}, {"auto": [(2, 1), (2, -1)]},
                 "Directional's vector field → two ±1 pairs (genus 1; not in Fig. 16)"),
    ]  # fmt: skip
    return [c for c in specs if Path(c.mesh).exists()]


def quick_cases() -> list[CaseSpec]:
    """Two small meshes for ``--quick``: the shared sphere and lilium, or built-ins."""
    shared = {c.name: c for c in shared_cases()}
    if "sphere" in shared and "lilium" in shared:
        return [shared["sphere"], shared["lilium"]]
    return [
        CaseSpec("icosphere:4", "icosphere:4", 4, {"auto": [(8, 1)]}, {"smoothest": True}),
        CaseSpec("annulus:8", "annulus:8", 4, {"auto": [(2, 1)]}, {"auto": [(2, -1)]}),
    ]


def load_mesh_arrays(spec: str) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` of a mesh file or a built-in spec."""
    if Path(spec).suffix.lower() in {".obj", ".off", ".ply"}:
        from polarinterp.io.mesh_io import load_mesh

        return load_mesh(spec)
    from polarinterp.mesh.generate import builtin_mesh

    return builtin_mesh(spec)


def free_vertices(mesh: Any) -> np.ndarray:
    """Interior vertices whose one-ring touches no boundary vertex."""
    import scipy.sparse as sp

    nv = mesh.n_vertices
    interior = np.zeros(nv, dtype=bool)
    interior[np.asarray(mesh.interior_vertices)] = True
    if interior.all():
        return np.arange(nv)
    E = np.vstack([mesh.F[:, [0, 1]], mesh.F[:, [1, 2]], mesh.F[:, [2, 0]]])
    A = sp.csr_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(nv, nv))
    A = A + A.T
    near = (A @ (~interior).astype(float)) > 0
    return np.flatnonzero(interior & ~near)


def farthest_points(mesh: Any, k: int, seed: int = 0) -> list[int]:
    """``k`` free, nearly flat vertices by farthest-point sampling in edge-graph distance.

    Candidates are free vertices (:func:`free_vertices`) whose angle defect is in the
    flattest 40 %: tips and creases of a coarse mesh cannot hold a singularity (the
    design would rotate by ≥ π/N across an edge there).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    if k == 0:
        return []
    cand = free_vertices(mesh)
    K = np.abs(np.asarray(mesh.angle_defect))[cand]
    cand = cand[K <= np.quantile(K, 0.4)]
    if cand.size < k:
        raise ValueError(f"{mesh.source}: only {cand.size} free vertices for {k} singularities")
    V, F = mesh.V, mesh.F
    E = np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    G = sp.csr_matrix((w, (E[:, 0], E[:, 1])), shape=(len(V), len(V)))
    G = G.maximum(G.T)
    rng = np.random.default_rng(seed)
    picked = [int(cand[rng.integers(cand.size)])]
    d = dijkstra(G, indices=picked[0])
    while len(picked) < k:
        v = int(cand[np.argmax(d[cand])])
        picked.append(v)
        d = np.minimum(d, dijkstra(G, indices=v))
    return picked


def make_keyframes(mesh: Any, spec: CaseSpec, tries: int = 6) -> list[Any]:
    """The two keyframe fields of ``spec`` (not timed), every designed one verified.

    Designs are legalised (``design_from_indices``: the smallest correction that keeps
    every edge rotation under π/N) and verified by principal matching. Vertices that
    cannot be regular at this N (sharp cones of a coarse mesh,
    :func:`~polarinterp.field.realisable.forced_indices`) get the admissible index nearest
    0, in place of one auto-placed singularity of that index when the recipe has one.
    Auto-placed singularities are re-sampled (another seed) only when the design
    refuses them (:class:`~polarinterp.errors.UnrealisableError`); after ``tries`` seeds
    the error propagates. ``spec.note`` records forced cones, re-sampling and the
    corrections' size.
    """
    from polarinterp.errors import UnrealisableError
    from polarinterp.field.design import design_from_indices, design_smoothest
    from polarinterp.field.realisable import forced_indices
    from polarinterp.io.fields import load_field

    recipes = [spec.key0, spec.key1]
    forced = forced_indices(mesh, spec.N)
    counts = [sum(c for c, _ in r.get("auto", [])) for r in recipes]
    notes: list[str] = []
    if forced and any("auto" in r for r in recipes):
        cones = ", ".join(f"vertex {v} takes {i:+d}/{spec.N}" for v, i in forced.items())
        notes.append(f"cones that cannot be regular at N={spec.N}: {cones}")
    last: Exception | None = None
    for seed in range(1, tries + 1):
        pts = farthest_points(mesh, 2 * max(counts) + len(forced), seed=seed) if max(counts) else []
        pts = [v for v in pts if v not in forced]
        out, fixes = [], []
        try:
            for i, r in enumerate(recipes):
                if "rawfield" in r:
                    f = load_field(mesh, r["rawfield"])
                elif r.get("smoothest"):
                    f = design_smoothest(mesh, spec.N, seed=i)
                else:
                    mine = iter(pts[i::2])
                    todo = [index for count, index in r.get("auto", []) for _ in range(count)]
                    for idx in forced.values():
                        if idx in todo:
                            todo.remove(idx)
                    sing = {next(mine): index for index in todo}
                    sing.update(forced)
                    res = design_from_indices(mesh, spec.N, sing, boundary=r.get("boundary"))
                    f = res.field
                    c = res.correction
                    fixes.append(
                        f"key {i}: corrected, {c.faces} faces by ≤ {c.max_angle:.3f} rad "
                        f"(edges {c.max_rotation_before:.2f} → {c.max_rotation_after:.2f} π/N)"
                        if c.applied else f"key {i}: no correction"
                    )
                if f.N != spec.N:
                    raise ValueError(f"{spec.name}: keyframe {i} has N={f.N}, expected {spec.N}")
                out.append(f)
        except UnrealisableError as exc:
            last = exc
            notes.append(f"seed {seed} refused ({exc}); re-sampled")
            continue
        notes += fixes
        if notes:
            spec.note += " (" + "; ".join(notes) + ")"
        return out
    raise RuntimeError(f"{spec.name}: no realisable keyframes in {tries} seeds") from last


@dataclass
class Case:
    """A prepared benchmark case: arrays, keyframes and the config's stages."""

    spec: CaseSpec
    config: str
    n: int
    V: np.ndarray
    F: np.ndarray
    keyframes: list[Any]
    stages: dict[str, Any]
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

    from polarinterp.config import build_backends, parse_config, resolve
    from polarinterp.mesh import TriMesh
    from polarinterp.registry import get_plugin_manager

    path = CONFIGS.get(str(config), Path(config))
    data = yaml.safe_load(Path(path).read_text())
    cfg = {
        "mesh": "icosphere:2",
        "N": spec.N,
        "frames": n,
        "keyframes": [{"design": {"method": "prescribed", "singularities": []}}] * 2,
        "stages": data.get("stages", {}),
        "backends": data.get("backends", {}),
    }
    pm = get_plugin_manager()
    observer = StageTimer()
    pm.register(observer, name=f"fig16-timer-{id(observer)}")
    resolved = resolve(parse_config(cfg, source=str(path), base_dir=Path(path).parent), pm)
    instances = build_backends(resolved, pm)

    def inst(b: Any) -> Any:
        return instances[(b.kind, b.name, json.dumps(b.options, sort_keys=True))]

    stages = {
        kind: pm.create_stage(
            kind, s.name, s.options, {k: inst(b) for k, b in resolved.stage_backends(kind).items()}
        )
        for kind, s in resolved.stages.items()
    }
    poisson = inst(resolved.backends["poisson"]) if "poisson" in resolved.backends else None
    geo_run = inst(resolved.backends["geodesic"]) if "geodesic" in resolved.backends else None
    geo = getattr(stages.get("splatter"), "backends", {}).get("geodesic", geo_run)
    V, F = arrays if arrays is not None else load_mesh_arrays(spec.mesh)
    if keyframes is None:
        mesh = TriMesh(V, F, source=spec.mesh, poisson=poisson)
        V, F, keys = mesh.V, mesh.F, make_keyframes(mesh, spec)
        del mesh
    else:
        V, F, keys = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64), keyframes
    names = {k: s.name for k, s in resolved.stages.items()}
    for k, s in resolved.stages.items():
        if s.backend is not None:
            names[k] += f" ({s.backend.name})"
    return Case(
        spec=spec, config=str(config), n=n, V=V, F=F, keyframes=keys, stages=stages,
        poisson=poisson, geodesic=geo, pm=pm, observer=observer, stage_names=names,
        backends={k: b.name for k, b in resolved.backends.items()},
    )  # fmt: skip


def run_once(case: Case) -> dict[str, Any]:
    """One timed run on a fresh mesh; seconds per paper column and per stage."""
    from polarinterp.plugins._common import site_geodesics

    from polarinterp.mesh import TriMesh
    from polarinterp.run.runner import run_stages

    obs = case.observer
    obs.reset()
    t_start = time.perf_counter()
    mesh = TriMesh(case.V, case.F, source=case.spec.mesh, validate=False, poisson=case.poisson)
    _ = mesh.topology, mesh.face_bases, mesh.transport, mesh.angle_defect, mesh.star1
    _ = mesh.laplacian_factor, mesh.generators, mesh.harmonic, mesh.dual_tree
    t_ops = time.perf_counter() - t_start
    t = time.perf_counter()
    sg = site_geodesics(mesh, case.geodesic)  # backend preparation (cached on the mesh)
    t_prep = time.perf_counter() - t
    clock: dict[str, float] = {}
    if sg.paths is sg.oracle:
        sg.oracle = sg.paths = _TimedGeodesic(sg.oracle, clock, obs)
    else:
        sg.oracle = _TimedGeodesic(sg.oracle, clock, obs)
        sg.paths = _TimedGeodesic(sg.paths, clock, obs)
    t = time.perf_counter()
    segments, stage_times = run_stages(
        mesh, case.keyframes, [0, case.n], case.stages, case.pm, geodesic_backend=case.geodesic
    )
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
    from polarinterp.pipeline.interpolate import Interpolation
    from polarinterp.pipeline.metrics import evaluate

    seg = res["segments"][0]
    n = case.n
    interp = Interpolation(
        N=case.spec.N, times=np.arange(n + 1) / n, angles=seg.angles,
        magnitudes=seg.magnitudes, vertex_indices=seg.vertex_indices,
        boundary_indices=seg.boundary_indices, generator_indices=seg.generator_indices,
        psi_v=np.zeros((n + 1, 0)), alpha=np.zeros((n + 1, 0)), psi_f=np.zeros((n + 1, 0)),
        gamma=np.zeros(n + 1), matchings=[], key_frames=[0, n],
        statuses={"reproduction_error": seg.reproduction_error},
    )  # fmt: skip
    m = evaluate(res["mesh"], interp, case.keyframes)
    return {
        "singularities_match": bool(m["singularities_match"]),
        "mismatched_frames": len(m.get("mismatched_frames", []) or []),
        "transfers": len(seg.matching),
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


def case_by_name(name: str) -> CaseSpec:
    """A shared or quick case by its name."""
    for c in [*shared_cases(), *quick_cases()]:
        if c.name == name:
            return c
    raise SystemExit(f"unknown case {name!r}")


# -- report ----------------------------------------------------------------------------------
def _f(x: float | None) -> str:
    if x is None:
        return "—"
    return f"{x:.3f}" if x < 10 else f"{x:.1f}"


def _ratio(p: float | None, o: float | None) -> str:
    if p is None or o is None or o <= 0 or p <= 0:
        return "—"  # no paper value (or the paper's rounds to 0.00)
    r = p / o
    return f"{r:.0f}×" if r >= 10 else f"{r:.1f}×"


def write_report(rows: list[dict], failed: list[dict], out: Path, args: Any) -> None:
    """``fig16.md``: paper vs ours per stage, ratios, targets."""
    lines = [
        "# Figure 16 benchmark: per-stage timings, paper vs polarinterp",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, "
        f"{os.cpu_count()} cores (shared with other work). Command: "
        f"`python benchmarks/fig16.py{' --quick' if args.quick else ''}` "
        f"(n = {args.n}, median of {args.repeats} runs after a warm-up, one process per "
        "mesh × config). Paper: MATLAB + MOSEK on a 4 GHz i7 (2015 iMac), Fig. 16.",
        "",
    ]
    if args.partial_note:
        lines += [f"**{args.partial_note}**", ""]
    for config in dict.fromkeys(r["config"] for r in rows):
        rs = [r for r in rows if r["config"] == config]
        st = rs[0]["stages"]
        lines += [
            f"## `configs/{config}.yaml` stage choices",
            "",
            "Stages: " + ", ".join(f"{k} = `{v}`" for k, v in st.items())
            + "; backends: " + ", ".join(f"{k} = `{v}`" for k, v in rs[0]["backends"].items()),
            "",
            "Seconds per paper column: **paper / ours / ratio paper÷ours**. "
            "Total = sum of the paper's eight columns vs our whole run "
            "(all columns + sync + magnitudes + glue).",
            "",
            "| mesh | paper V | our V | our F | "
            + " | ".join(PAPER_COLUMNS) + " | Sync | Mag+glue | total paper | total ours | ratio |",
            "|" + "---|" * (len(PAPER_COLUMNS) + 9),
        ]  # fmt: skip
        for r in rs:
            p = PAPER.get(r["name"])
            c = r["cols"]
            cells = []
            for i, col in enumerate(PAPER_COLUMNS):
                pv = p["t"][i] if p else None
                cells.append(f"{_f(pv)} / {_f(c[col])} / {_ratio(pv, c[col])}")
            ptot = sum(p["t"]) if p else None
            tot = r["detail"]["total"]
            lines.append(
                f"| {r['name']} | {p['V'] if p else '—'} | {r['V']} | {r['F']} | "
                + " | ".join(cells)
                + f" | {_f(c['Sync'])} | {_f(c['Magnitudes'] + c['Glue'])}"
                + f" | {_f(ptot)} | {_f(tot)} | {_ratio(ptot, tot)} |"
            )
        lines += [
            "",
            "Split of the merged columns (medians, s): Preprocess = operators + decomposition; "
            "Geodesic = preparation + matching-cost distance fields (runner glue) + queries "
            "inside the splatter (paths, loop end points); largest column share; quality "
            "check of the warm-up run (prescribed indices recovered in every frame).",
            "",
            "| mesh | N | g | loops | operators | decompose | geo prep | geo costs | "
            "geo in splat | largest column (share) | singularities match | peak RSS (MiB) |",
            "|" + "---|" * 12,
        ]
        for r in rs:
            d, c = r["detail"], r["cols"]
            big = max(OUR_COLUMNS, key=lambda k: c[k])
            q = r["quality"]
            qm = "—" if not q else ("yes" if q["singularities_match"] else
                                    f"no ({q['mismatched_frames']} frames)")  # fmt: skip
            lines.append(
                f"| {r['name']} | {r['N']} | {r['genus']} | {r['loops']} | {_f(d['ops'])} | "
                f"{_f(d['decompose'])} | {_f(d['geo_prep'])} | {_f(d['geo_glue'])} | "
                f"{_f(d['geo_splat'])} | {big} ({100 * c[big] / d['total']:.0f} %) | {qm} | "
                f"{r['peak_rss_mib']:.0f} |"
            )
        lines += ["", "Keyframes:", ""]
        lines += [f"- {r['name']}: {r['note']}" for r in rs]
        lines.append("")
    if failed:
        lines += ["## Cases that did not finish", ""]
        lines += [f"- {f['name']} × {f['config']}: {f['why']}" for f in failed]
        lines.append("")
    lines += targets_section(rows)
    if args.notes and Path(args.notes).exists():
        lines += ["", Path(args.notes).read_text().rstrip(), ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


def targets_section(rows: list[dict]) -> list[str]:
    """The issue's targets, checked per mesh and config."""
    lines = [
        "## Targets (issue 5)",
        "",
        "1. total ≥ 20× faster than the paper's Fig. 16 total; 2. no column more than half "
        "of the total; 3. geodesics not an outlier (here: Geodesic ≤ 25 % of the total).",
        "",
        "| mesh | config | paper total | ours | speed-up | ≥ 20× (short by) | speed-up w/o sync "
        "| largest column | ≤ 50 % | Geodesic share | ≤ 25 % |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        p = PAPER.get(r["name"])
        tot = r["detail"]["total"]
        c = r["cols"]
        big = max(OUR_COLUMNS, key=lambda k: c[k])
        share = c[big] / tot
        gshare = c["Geodesic"] / tot
        ptot = sum(p["t"]) if p else None
        sp_ = ptot / tot if p else None
        short = "" if sp_ is None or sp_ >= 20 else f" ({20 / sp_:.1f}× short)"
        lines.append(
            f"| {r['name']} | {r['config']} | {_f(ptot)} | {_f(tot)} | {_ratio(ptot, tot)} | "
            f"{'—' if sp_ is None else ('yes' if sp_ >= 20 else '**no**' + short)} | "
            f"{_ratio(ptot, tot - c['Sync'])} | {big} | "
            f"{'yes' if share <= 0.5 else f'**no** ({100 * share:.0f} %)'} | "
            f"{100 * gshare:.0f} % | {'yes' if gshare <= 0.25 else '**no**'} |"
        )
    return lines


def run_subprocess(spec: CaseSpec, config: str, args: Any) -> dict:
    """One mesh × config in its own process, bounded by ``--timeout``."""
    cmd = [sys.executable, __file__, "--case", spec.name, "--config", config,
           "--n", str(args.n), "--repeats", str(args.repeats)]  # fmt: skip
    if args.no_check:
        cmd.append("--no-check")
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return {"name": spec.name, "config": config, "why": f"timeout after {args.timeout} s"}
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        return {"name": spec.name, "config": config, "why": f"exit {proc.returncode}: {tail}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def keyframes_report(cases: list[CaseSpec], out: Path) -> int:
    """``--keyframes-only``: build every case's keyframes, check them, write a table.

    Each designed keyframe is checked once more here by principal matching against the
    indices it was designed with (the design verifies itself too); the check is
    independent of the interpolation, which is not run.
    """
    from polarinterp.field import field_indices
    from polarinterp.mesh import TriMesh

    lines = [
        "# Figure 16 keyframes: construction and verification",
        "",
        "Command: `python benchmarks/fig16.py --keyframes-only`. Per mesh: seconds to build "
        "both keyframes (designs include their legal correction), singular vertices of each "
        "keyframe as principal matching finds them, and the notes of the construction.",
        "",
        "| mesh | N | V | build (s) | singular vertices (key 0 / key 1) | index theorem | notes |",
        "|---|---|---|---|---|---|---|",
    ]
    bad = 0
    for spec in cases:
        mesh = TriMesh.load(spec.mesh)
        t = time.perf_counter()
        try:
            keys = make_keyframes(mesh, spec)
        except Exception as exc:  # reported per mesh, and the exit status says so
            bad += 1
            lines.append(f"| {spec.name} | {spec.N} | {mesh.n_vertices} | — | — | — | "
                         f"**failed**: {type(exc).__name__}: {exc} |")  # fmt: skip
            print(f"{spec.name}: FAILED {exc}", flush=True)
            continue
        el = time.perf_counter() - t
        idx = [field_indices(mesh, f)[1] for f in keys]
        sv = " / ".join(str(len(i.singularities())) for i in idx)
        ok = all(i.theorem_holds for i in idx)
        bad += not ok
        lines.append(f"| {spec.name} | {spec.N} | {mesh.n_vertices} | {el:.2f} | {sv} | "
                     f"{'holds' if ok else '**fails**'} | {spec.note} |")  # fmt: skip
        print(f"{spec.name}: {el:.2f} s, singular {sv}; {spec.note}", flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small meshes, n = 10")
    ap.add_argument("--n", type=int, default=None, help="frames (default 50; --quick: 10)")
    ap.add_argument("--repeats", type=int, default=None, help="timed runs (default 3)")
    ap.add_argument("--configs", default="paper,fast")
    ap.add_argument("--meshes", default=None, help="comma-separated case names")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per mesh × config")
    ap.add_argument("--out", default=None)
    ap.add_argument("--json", default="/tmp/fig16.jsonl", help="raw results, one per line")
    ap.add_argument("--resume", action="store_true", help="reuse cases already in --json")
    ap.add_argument("--notes", default=None, help="markdown appended to the report")
    ap.add_argument("--partial-note", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--no-check", action="store_true", help="skip the quality check")
    ap.add_argument("--keyframes-only", action="store_true",
                    help="only build and verify the keyframes (no interpolation)")  # fmt: skip
    ap.add_argument("--case", help=argparse.SUPPRESS)
    ap.add_argument("--config", help=argparse.SUPPRESS)
    args = ap.parse_args()
    args.n = args.n or (10 if args.quick else 50)
    args.repeats = args.repeats or 3
    if args.case:
        r = bench_case(case_by_name(args.case), args.config, args.n, args.repeats,
                       not args.no_check)  # fmt: skip
        print(json.dumps(r))
        return 0
    if args.quick:
        cases = quick_cases()
    else:
        if not SHARED.is_dir():
            print(f"fig16: {SHARED} is absent; nothing to benchmark (try --quick)")
            return 0
        cases = shared_cases()
    if args.meshes:
        want = args.meshes.split(",")
        cases = [c for c in cases if c.name in want]
    if args.keyframes_only:
        return keyframes_report(cases, Path(args.out or "/tmp/fig16-keyframes.md"))
    out = Path(args.out) if args.out else (
        Path("/tmp/fig16-quick.md") if args.quick else ROOT / "benchmarks/results/fig16.md"
    )  # fmt: skip
    done: dict[tuple[str, str], dict] = {}
    jpath = Path(args.json)
    if args.resume and jpath.exists():
        for line in jpath.read_text().splitlines():
            r = json.loads(line)
            if r.get("n") == args.n:
                done[(r["name"], r["config"])] = r
    rows: list[dict] = []
    failed: list[dict] = []
    for config in args.configs.split(","):
        for spec in cases:
            r = done.get((spec.name, config))
            if r is None:
                t = time.perf_counter()
                r = run_subprocess(spec, config, args)
                with jpath.open("a") as fh:
                    fh.write(json.dumps(r) + "\n")
                el = time.perf_counter() - t
            else:
                el = 0.0
            if "why" in r:
                failed.append(r)
                print(f"{spec.name} × {config}: FAILED {r['why']}", flush=True)
            else:
                rows.append(r)
                print(f"{spec.name} × {config}: total {r['detail']['total']:.2f} s "
                      f"(case {el:.0f} s) {r['quality']}", flush=True)  # fmt: skip
            write_report(rows, failed, out, args)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
