"""Benchmark: the paper's Figure 16 per-stage timings, run as the study ``studies/fig16.yaml``.

The runs are the study's cells (every shared mesh × the stage choices of
``configs/paper.yaml`` and ``configs/fast.yaml``, ``n = 50`` frames, a warm-up per worker
and mesh, the median of 3 runs, each on a freshly built mesh: ``cache_meshes: 0``), run
by :func:`polarinterp.study.run_study` — the same resolve → assemble → run path as
``polarinterp run``. This script

1. designs each mesh's two keyframes once with the recipes of ``benchmarks/cases.py``
   (singular structures like the paper's; not timed) and keeps them as ``.npz`` in
   ``benchmarks/cache/fig16/`` (redesigned when the mesh file or the recipe changes);
2. runs the study (restricted to ``--meshes`` / ``--configs``, with ``--n`` frames and
   ``--repeats``) into ``--results`` (default ``benchmarks/cache/fig16/study``; cells
   already there are not run again: ``--rerun`` forces);
3. renders ``benchmarks/results/fig16.md`` from the results table.

Columns (paper → ours, medians of the timed runs, from the results table):

* Preprocess → ``seconds.preprocessor`` (the decomposition of both keyframes, which
  builds the mesh operators it needs: topology, ``Δ0`` factorisation, generators,
  harmonic basis, dual tree — on a fresh mesh every run);
* Geodesic → ``matching_problem.seconds`` (the runner's matching costs: geodesic backend
  preparation and the sites' distance fields); the path queries the splatter makes are in
  Splat;
* Matching (§5) → ``matcher``; Splat (§6) → ``splatter``; K_v optim (§6) →
  ``boundary_optimizer``; Generator (§7) → ``generator_solver``; Detail (§8) →
  ``detail_interpolator``; Recon (§9) → ``reconstructor``; plus Sync (eq. 9,
  ``synchronizer``), Mag (``magnitude_interpolator``) and Glue (the rest of the runner's
  work between stages);
* total → ``seconds.pipeline`` (stages + glue; reading the files, the quality metrics and
  the baseline are not counted, as in the paper).

4. then (unless ``--no-floor``) measures, in this process and per mesh, the floor of the
   method (:func:`floor.floor_seconds`) right before each of ``--repeats`` runs of the
   fast choices (:func:`floor_runs`): the "Fast choices against the floor" table.

Usage::

    python benchmarks/fig16.py                      # all shared meshes × {paper, fast}
    python benchmarks/fig16.py --quick              # sphere and lilium, n = 10, 1 run
    python benchmarks/fig16.py --meshes lion,beetle --configs fast --repeats 5 --workers 2
    python benchmarks/fig16.py --keyframes-only     # only build + verify the keyframes
    python benchmarks/fig16.py --reuse-floor --notes benchmarks/results/fig16-notes.md
                                                    # render again, nothing re-measured

``--quick`` writes ``/tmp/fig16-quick.md`` unless ``--out``. Without ``../shared`` there
is nothing to run.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

# the floor rounds run in this process: BLAS pinned to one thread as in the study's
# workers (polarinterp/study/executor.py), set before numpy loads its BLAS. Unpinned
# OpenBLAS on this loaded 2-core machine spin-waits in small dense products: duck's run
# measured 0.275 s unpinned against 0.114 s pinned (floor 0.013 s either way)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):  # fmt: skip
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from cases import ROOT, SHARED, CaseSpec, make_keyframes, shared_cases  # noqa: E402

STUDY = ROOT / "studies" / "fig16.yaml"
KEYS = ROOT / "benchmarks" / "cache" / "fig16"
PAPER_COLUMNS = [
    "Preprocess", "Geodesic", "Matching", "Splat", "K_v optim", "Generator", "Detail", "Recon",
]  # fmt: skip
OUR_COLUMNS = [*PAPER_COLUMNS, "Sync", "Magnitudes", "Glue"]
SOURCE = {  # our column → results-table column
    "Preprocess": "seconds.preprocessor", "Geodesic": "matching_problem.seconds",
    "Matching": "seconds.matcher", "Splat": "seconds.splatter",
    "K_v optim": "seconds.boundary_optimizer", "Generator": "seconds.generator_solver",
    "Detail": "seconds.detail_interpolator", "Recon": "seconds.reconstructor",
    "Sync": "seconds.synchronizer", "Magnitudes": "seconds.magnitude_interpolator",
}  # fmt: skip

# The paper's Fig. 16 (seconds; MATLAB + MOSEK, 4 GHz i7, 2015 iMac): |V|, |F|, g, |V_B|,
# |B| and the eight stage columns.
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


# -- keyframes -------------------------------------------------------------------------------
def _recipe_key(spec: CaseSpec) -> str:
    mesh = Path(spec.mesh)
    h = hashlib.sha256(mesh.read_bytes() if mesh.is_file() else spec.mesh.encode())
    h.update(json.dumps([spec.N, spec.key0, spec.key1], sort_keys=True, default=str).encode())
    return h.hexdigest()


def prepare_keyframes(specs: list[CaseSpec], directory: Path = KEYS) -> dict[str, str]:
    """Design (once) and save the two keyframes of every case; returns the notes by name.

    ``directory/<name>-k0.npz``, ``-k1.npz`` and ``<name>.json`` (the mesh file's and the
    recipe's hash, and the design's note); a case whose hash changed is designed again.
    """
    from polarinterp.io.fields import save_field
    from polarinterp.mesh import TriMesh

    directory.mkdir(parents=True, exist_ok=True)
    notes = {}
    for spec in specs:
        meta = directory / f"{spec.name}.json"
        key = _recipe_key(spec)
        if meta.is_file():
            data = json.loads(meta.read_text())
            if data.get("key") == key and all(
                (directory / f"{spec.name}-k{i}.npz").is_file() for i in (0, 1)
            ):
                notes[spec.name] = data["note"]
                continue
        print(f"fig16: designing the keyframes of {spec.name}", flush=True)
        mesh = TriMesh.load(spec.mesh)
        fields = make_keyframes(mesh, spec)
        for i, f in enumerate(fields):
            save_field(mesh, f, directory / f"{spec.name}-k{i}.npz")
        meta.write_text(json.dumps({"key": key, "note": spec.note}, indent=1) + "\n")
        notes[spec.name] = spec.note
    return notes


# -- the study -------------------------------------------------------------------------------
def load_model(path: Path = STUDY) -> Any:
    """The study file as a :class:`~polarinterp.study.StudyModel`."""
    from polarinterp.study import StudyModel

    return StudyModel.model_validate(yaml.safe_load(path.read_text()))


def restrict(model: Any, meshes: list[str], configs: list[str], n: int, repeats: int) -> Any:
    """The study with only these cases and configs, ``n`` frames and ``repeats`` runs."""
    from polarinterp.study import AxisValues

    model = model.select({"mesh": meshes, "base": configs})
    axes = dict(model.axes)
    axes["frames"] = AxisValues(values=[n])
    return model.model_copy(update={"axes": axes, "repeats": repeats})


# -- the floor -------------------------------------------------------------------------------
#: The floor's parts done inside each stage: the first solve with ``Δ0`` (its
#: factorisation) in the preprocessor, the potentials' solves in eq. 6, the face
#: Laplacian's factorisation and solves in eq. 8.
FLOOR_WORK = {
    "preprocessor": ("factor_vertex",),
    "boundary_optimizer": ("solve_vertex",),
    "detail_interpolator": ("factor_face", "solve_face"),
}


def largest_stage(
    stages: dict[str, float], parts: dict[str, float], run: float
) -> tuple[str, float, float]:
    """The largest stage, its share of ``run`` and its share net of the floor's own work.

    The target "largest stage ≤ 35 % of a run unless it is the floor's own work" is met
    when the net share (the stage minus the floor parts it does, :data:`FLOOR_WORK`,
    measured in the same round) is ≤ 35 %.
    """
    big = max(stages, key=stages.get)
    own = sum(parts.get(p, 0.0) for p in FLOOR_WORK.get(big, ()))
    return big, stages[big] / run, max(stages[big] - own, 0.0) / run


def floor_run_config(spec: CaseSpec, n: int, config: str = "fast") -> Any:
    """The ``RunConfig`` of a floor round: ``configs/<config>.yaml`` on the case's mesh
    and benchmark keyframes, ``n`` frames, no baseline."""
    from polarinterp.config.models import RunConfig

    base = yaml.safe_load((ROOT / "configs" / f"{config}.yaml").read_text())
    cfg = dict(base, mesh=spec.mesh, N=spec.N, frames=n)
    cfg["keyframes"] = [{"npz": str(KEYS / f"{spec.name}-k{i}.npz")} for i in (0, 1)]
    cfg["output"] = dict(cfg.get("output") or {}, baseline=False)
    return RunConfig.model_validate(cfg)


def floor_runs(specs: list[CaseSpec], n: int, repeats: int, config: str = "fast") -> list[dict]:
    """Per mesh, in this process: the floor, then a run of ``configs/<config>.yaml``, alternately.

    After one warm-up run, each of ``repeats`` rounds measures
    :func:`floor.floor_seconds` (one repetition) and right after it one run on a freshly
    built mesh (``run_config``, as the study's cells: ``seconds.pipeline`` = total minus
    the setup entries); the ratio is taken per round, so machine load hits both alike.
    Returns one row per mesh: medians of the floor, the run and the ratio, the largest
    stage and its share, and the load average before and after.
    """
    import statistics

    from floor import floor_seconds

    from polarinterp.run import run_config

    rows = []
    for spec in specs:
        rc = floor_run_config(spec, n, config)
        load0 = os.getloadavg()[0]
        res = run_config(rc)  # warm-up (imports, caches of the process)
        V, F = res.mesh.V, res.mesh.F
        fl, run, ratio, stages, parts = [], [], [], [], []
        for _ in range(repeats):
            f = floor_seconds(V, F, n, repeats=1)
            res = run_config(rc)
            r = res.wall_time - sum(res.setup_times.values())
            fl.append(f["total"])
            parts.append(f)
            run.append(r)
            ratio.append(r / f["total"])
            stages.append({k: v["seconds"] for k, v in res.stage_times.items()})
        k = int(np.argsort(ratio)[len(ratio) // 2])  # the median round
        big, share, beyond = largest_stage(stages[k], parts[k], run[k])
        rows.append({
            "name": spec.name, "V": int(V.shape[0]), "floor": statistics.median(fl),
            "run": statistics.median(run), "ratio": statistics.median(ratio),
            "largest": big, "share": share, "beyond_floor": beyond, "parts": parts[k],
            "stages": stages[k], "load": (load0, os.getloadavg()[0]),
        })  # fmt: skip
        print(f"floor: {spec.name}: floor {rows[-1]['floor']:.3f} s, run {rows[-1]['run']:.3f} s, "
              f"ratio {rows[-1]['ratio']:.2f}", flush=True)  # fmt: skip
    return rows


def floor_section(rows: list[dict], n: int, repeats: int) -> list[str]:
    """The run/floor table of ``fig16.md``."""
    lines = [
        "## Fast choices against the floor",
        "",
        f"The floor (`benchmarks/floor.py`): CHOLMOD of `Δ0` and of the face Laplacian, "
        f"2n + n back-substitutions (n = {n}), operators assembled from scratch: what no "
        "implementation of the method avoids. Measured in this process right before each of "
        f"{repeats} runs of `configs/fast.yaml` on a freshly built mesh (one warm-up run "
        "first); medians; the ratio is taken per round; the floor's parts and the stages are "
        "those of the median round. Target: run ≤ 2× floor; the largest stage ≤ 35 % of the "
        "run unless it is the floor's own work (its share net of the floor parts it does: the "
        "Δ0 factorisation in the preprocessor, the 2n solves in eq. 6, the face Laplacian "
        "in eq. 8). Load = the 1-minute "
        "load average before / after the mesh's rounds (2 cores, shared machine).",
        "",
        "| mesh | V | floor (s) | Δ0 factor | 2n solves | face factor | n solves | run (s) "
        "| run / floor | ≤ 2× | largest stage (share; net of floor work) | ≤ 35 % | load |",
        "|" + "---|" * 13,
    ]
    for r in rows:
        p = r["parts"]
        lines.append(
            f"| {r['name']} | {r['V']} | {r['floor']:.3f} | {p['factor_vertex']:.3f} | "
            f"{p['solve_vertex']:.3f} | {p['factor_face']:.3f} | {p['solve_face']:.3f} | "
            f"{r['run']:.3f} | {r['ratio']:.2f}× | {'yes' if r['ratio'] <= 2 else '**no**'} | "
            f"{r['largest']} ({100 * r['share']:.0f} %; {100 * r['beyond_floor']:.0f} %) | "
            f"{'yes' if r['beyond_floor'] <= 0.35 else '**no**'} | "
            f"{r['load'][0]:.1f} / {r['load'][1]:.1f} |"
        )
    return [*lines, ""]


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



def _floor_cells(r: dict | None) -> str:
    if r is None:
        return " — | — |"
    return f" {_f(r['floor'])} | {r['ratio']:.2f}× |"


def _median(rows: Any, col: str) -> float:
    if col not in rows:
        return 0.0
    v = rows[col].dropna()
    return float(v.median()) if len(v) else 0.0


def table_rows(df: Any) -> tuple[list[dict], list[dict]]:
    """Per (config, mesh): median columns and the quality of every timed run; failures."""
    rows, failed = [], []
    timed = df[df["timed"].astype(bool)]
    for (config, name), g in timed.groupby(["base", "mesh"], sort=False):
        ok = g[g["status"] == "ok"]
        if ok.empty:
            bad = g.iloc[0]
            failed.append({"name": name, "config": config,
                           "why": f"{bad.get('error_type')}: {bad.get('error_message')}"})
            continue
        cols = {c: _median(ok, src) for c, src in SOURCE.items()}
        total = _median(ok, "seconds.pipeline")
        cols["Glue"] = _median(ok, "seconds.glue") - cols["Geodesic"]
        first = ok.iloc[0]
        stages = {c.removeprefix("choice."): first[c] for c in ok.columns
                  if c.startswith("choice.")}
        backends = {c.removeprefix("backend."): first[c] for c in ok.columns
                    if c.startswith("backend.")}
        mism = int(ok["n_mismatched_frames"].max())
        rows.append({
            "name": name, "config": config, "V": int(first["n_vertices"]),
            "F": int(first["n_faces"]), "genus": int(first["genus"]),
            "loops": int(first["n_boundary_loops"]), "N": int(first["N"]),
            "cols": cols, "total": total, "runs": len(ok),
            "read": _median(ok, "seconds.setup.mesh"),
            "keys": _median(ok, "seconds.setup.keyframes"),
            "sing": bool(ok["singularities_match"].astype(bool).all()), "mismatched": mism,
            "peak": float(ok["peak_rss_mib"].max()), "stages": stages, "backends": backends,
        })
    return rows, failed


def render(df: Any, notes: dict[str, str], args: Any) -> str:
    """``fig16.md``: paper vs ours per stage, ratios, targets."""
    import platform

    rows, failed = table_rows(df)
    first = df.iloc[0] if len(df) else {}
    fr = getattr(args, "floor_rows", None) or []
    floors = {"fast": {r["name"]: r for r in fr}} if fr else {}
    lines = [
        "# Figure 16 benchmark: per-stage timings, paper vs polarinterp",
        "",
        f"Machine: {first.get('cpu_model', platform.processor())}, "
        f"{first.get('cpus', os.cpu_count())} cores (shared with other work), BLAS threads "
        f"{first.get('blas_threads', '?')}, Python {platform.python_version()}. Command: "
        f"`python benchmarks/fig16.py{' --quick' if args.quick else ''}` — the study "
        f"`studies/fig16.yaml` (n = {args.n}, median of {args.repeats} runs after a warm-up "
        f"per worker and mesh, every run on a freshly built mesh, {args.workers} worker(s)). "
        "Paper: MATLAB + MOSEK on a 4 GHz i7 (2015 iMac), Fig. 16.",
        "",
    ]
    for config in dict.fromkeys(r["config"] for r in rows):
        rs = [r for r in rows if r["config"] == config]
        st = rs[0]["stages"]
        lines += [
            f"## `configs/{config}.yaml` stage choices",
            "",
            "Stages: " + ", ".join(f"{k} = `{v}`" for k, v in st.items())
            + "; backends: " + ", ".join(f"{k} = `{v}`" for k, v in rs[0]["backends"].items()),
            "",
            "Seconds per paper column: **paper / ours / ratio paper÷ours**. Geodesic = the "
            "matching costs (geodesic preparation + site distance fields); Total = the sum of "
            "the paper's eight columns vs our whole pipeline (all columns + sync + magnitudes "
            "+ glue)."
            + (" floor = the method's floor on the mesh and ours ÷ floor its ratio to a run "
               "measured right after it (median of the rounds of the floor table below)."
               if config in floors else ""),
            "",
            "| mesh | paper V | our V | our F | "
            + " | ".join(PAPER_COLUMNS) + " | Sync | Mag+glue | total paper | total ours | ratio |"
            + (" floor | ours ÷ floor |" if config in floors else ""),
            "|" + "---|" * (len(PAPER_COLUMNS) + 9 + 2 * (config in floors)),
        ]  # fmt: skip
        for r in rs:
            p = PAPER.get(r["name"])
            c = r["cols"]
            cells = []
            for i, col in enumerate(PAPER_COLUMNS):
                pv = p["t"][i] if p else None
                cells.append(f"{_f(pv)} / {_f(c[col])} / {_ratio(pv, c[col])}")
            ptot = sum(p["t"]) if p else None
            lines.append(
                f"| {r['name']} | {p['V'] if p else '—'} | {r['V']} | {r['F']} | "
                + " | ".join(cells)
                + f" | {_f(c['Sync'])} | {_f(c['Magnitudes'] + c['Glue'])}"
                + f" | {_f(ptot)} | {_f(r['total'])} | {_ratio(ptot, r['total'])} |"
                + (_floor_cells(floors[config].get(r["name"])) if config in floors else "")
            )
        lines += [
            "",
            "Per mesh: reading the mesh file and the keyframes (not in the totals), the "
            "largest column's share, the quality of every timed run (prescribed indices "
            "recovered in every frame) and the peak resident memory of a run.",
            "",
            "| mesh | N | g | loops | read mesh | read keyframes | largest column (share) "
            "| singularities match | peak RSS (MiB) |",
            "|" + "---|" * 9,
        ]
        for r in rs:
            c = r["cols"]
            big = max(OUR_COLUMNS, key=lambda k: c[k])
            qm = "yes" if r["sing"] else f"no ({r['mismatched']} frames)"
            share = 100 * c[big] / r["total"] if r["total"] > 0 else math.nan
            lines.append(
                f"| {r['name']} | {r['N']} | {r['genus']} | {r['loops']} | {_f(r['read'])} "
                f"| {_f(r['keys'])} | {big} ({share:.0f} %) | {qm} | {r['peak']:.0f} |"
            )
        lines += ["", "Keyframes:", ""]
        lines += [f"- {r['name']}: {notes.get(r['name'], '')}" for r in rs]
        lines.append("")
    if failed:
        lines += ["## Cases that did not finish", ""]
        lines += [f"- {f['name']} × {f['config']}: {f['why']}" for f in failed]
        lines.append("")
    lines += targets_section(rows, fr)
    if fr:
        lines += ["", *floor_section(args.floor_rows, args.n, args.repeats)]
    if args.notes and Path(args.notes).exists():
        lines += ["", Path(args.notes).read_text().rstrip(), ""]
    return "\n".join(lines) + "\n"


def targets_section(rows: list[dict], floor_rows: list[dict] | None = None) -> list[str]:
    """The speed targets, checked per mesh.

    Fast choices: a run ≤ 2× the floor (:func:`floor_runs`), the largest stage ≤ 35 % of
    the run net of the floor's own work (:func:`largest_stage`); the paper's choices: ≥ 10×
    faster than the paper's Fig. 16 total.
    """
    fl = {r["name"]: r for r in floor_rows or []}
    paper = {r["name"]: r for r in rows if r["config"] == "paper"}
    names = list(dict.fromkeys([*fl, *paper]))
    lines = [
        "## Targets",
        "",
        "Fast choices (`configs/fast.yaml`): 1. run ≤ 2× the floor; 2. largest stage ≤ 35 % "
        "of the run, net of the floor's own work. Paper's choices (`configs/paper.yaml`): "
        "3. total ≥ 10× faster than the paper's Fig. 16 total.",
        "",
        "| mesh | fast: run ÷ floor | 1. ≤ 2× | fast: largest stage (share; net) | 2. ≤ 35 % "
        "| paper total | paper choices, ours | speed-up | 3. ≥ 10× |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        f, r = fl.get(name), paper.get(name)
        p = PAPER.get(name)
        ptot = sum(p["t"]) if p else None
        c1 = c2 = c3 = c4 = "—"
        if f is not None:
            c1 = f"{f['ratio']:.2f}×"
            c2 = "yes" if f["ratio"] <= 2 else "**no**"
            c3 = f"{f['largest']} ({100 * f['share']:.0f} %; {100 * f['beyond_floor']:.0f} %)"
            c4 = "yes" if f["beyond_floor"] <= 0.35 else "**no**"
        ours = r["total"] if r is not None else None
        sp_ = ptot / ours if ptot and ours else None
        c5 = "—" if sp_ is None else ("yes" if sp_ >= 10 else "**no**")
        lines.append(
            f"| {name} | {c1} | {c2} | {c3} | {c4} | {_f(ptot)} | {_f(ours)} | "
            f"{_ratio(ptot, ours)} | {c5} |"
        )
    return lines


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
    ap.add_argument("--quick", action="store_true", help="sphere and lilium, n = 10, 1 run")
    ap.add_argument("--n", type=int, default=None, help="frames (default 50; --quick: 10)")
    ap.add_argument("--repeats", type=int, default=None, help="timed runs (default 3)")
    ap.add_argument("--configs", default="paper,fast")
    ap.add_argument("--meshes", default=None, help="comma-separated case names")
    ap.add_argument("--workers", type=int, default=1,
                    help="worker processes (default 1: one run at a time, as the paper)")
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler to run on instead")
    ap.add_argument("--results", default=str(KEYS / "study"), help="the study's results directory")
    ap.add_argument("--rerun", action="store_true", help="run every cell again")
    ap.add_argument("--out", default=None)
    ap.add_argument("--notes", default=None, help="markdown appended to the report")
    ap.add_argument("--no-floor", action="store_true",
                    help="skip the floor measurement (run/floor of the fast choices)")
    ap.add_argument("--reuse-floor", action="store_true",
                    help="render with the floor rounds saved by the last run (RESULTS-floor.json)")
    ap.add_argument("--keyframes-only", action="store_true",
                    help="only build and verify the keyframes (no interpolation)")  # fmt: skip
    args = ap.parse_args()
    args.n = args.n or (10 if args.quick else 50)
    args.repeats = args.repeats or (1 if args.quick else 3)
    if not SHARED.is_dir():
        print(f"fig16: {SHARED} is absent; nothing to benchmark")
        return 0
    specs = shared_cases()
    want = (args.meshes.split(",") if args.meshes
            else ["sphere", "lilium"] if args.quick else [c.name for c in specs])
    specs = [c for c in specs if c.name in want]
    if args.keyframes_only:
        return keyframes_report(specs, Path(args.out or "/tmp/fig16-keyframes.md"))
    notes = prepare_keyframes(specs)
    from polarinterp.study import parse_study, run_study
    from polarinterp.study.progress import RichStudyProgress, StudyProgress

    model = restrict(load_model(), [c.name for c in specs], args.configs.split(","),
                     args.n, args.repeats)
    study = parse_study(model, source=str(STUDY), base_dir=STUDY.parent)
    progress = RichStudyProgress() if sys.stderr.isatty() else StudyProgress()
    df = run_study(study, output=args.results, workers=args.workers,
                   scheduler=args.scheduler, rerun=args.rerun, progress=progress)
    # beside the study's directory, not in it (a study's directory holds only what it writes)
    saved = Path(args.results).parent / f"{Path(args.results).name}-floor.json"
    if args.reuse_floor:  # render again from the last floor rounds (e.g. edited notes)
        if not saved.is_file():
            print(f"fig16: --reuse-floor: {saved} is absent (run without it first)")
            return 2
        args.floor_rows = json.loads(saved.read_text())
    elif args.no_floor or "fast" not in args.configs.split(","):
        args.floor_rows = None
    else:
        args.floor_rows = floor_runs(specs, args.n, args.repeats)
        saved.write_text(json.dumps(args.floor_rows, indent=1) + "\n")
    out = Path(args.out) if args.out else (
        Path("/tmp/fig16-quick.md") if args.quick else ROOT / "benchmarks/results/fig16.md"
    )  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(df, notes, args))
    print(f"wrote {out} (results table: {args.results}/results.parquet)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
