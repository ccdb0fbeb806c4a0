"""Benchmark: the paper's Figure 16 per-stage timings on the shared meshes.

For every mesh of ``../shared/meshes`` (skipped with a message when absent) and for the
stage choices of ``configs/paper.yaml`` and ``configs/fast.yaml``: two keyframes with
singular structures like the paper's, ``n = 50`` frames, one **subprocess per
(mesh × config)**, a warm-up run and the median of ``--repeats`` (default 3) timed runs.
Every run builds a fresh :class:`~polarinterp.mesh.TriMesh` (so operators, their
factorisations and the geodesic preparation are paid each time) and calls the stages
through the stage-driven runner :func:`polarinterp.run.run_stages`; per-stage wall times
come from a ``polarinterp_after_stage`` observer plugin (``benchmarks/harness.py``; the
cases are in ``benchmarks/cases.py``).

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
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from cases import ROOT, SHARED, CaseSpec, case_by_name, make_keyframes, quick_cases, shared_cases
from harness import OUR_COLUMNS, PAPER_COLUMNS, bench_case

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
    """The project's speed targets, checked per mesh and config."""
    lines = [
        "## Targets",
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
