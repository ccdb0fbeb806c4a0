"""Benchmark: scaling of the whole pipeline in faces and frames.

A sphere (``icosphere:S``) and a torus (``torus:NU``) at about 10k, 100k and 1M faces,
``n`` = 10, 50, 200 frames, the stage choices of ``configs/fast.yaml``, N = 1 (sphere:
two +1 singularities move to two other places; torus: a ±1 pair moves). Each case runs
in its own process (:func:`harness.run_once`: fresh mesh, operators, geodesics, every
stage; keyframe design is done beforehand by a separate process and loaded from
``/tmp``, so it counts neither in the time nor in the peak memory). The parent polls
the child's resident set and kills it above ``--rss-limit``; each case is bounded by
``--timeout``; with ``--stop-at HH:MM`` the remaining cases are skipped and listed.

Writes ``benchmarks/results/scaling.md`` and ``benchmarks/results/scaling.png``
(log-log time vs faces and vs frames with fitted slopes; needs matplotlib, the
``bench`` extra).

``--mode run`` measures what a user runs instead: ``polarinterp run CONFIG -o OUT`` in a
fresh process per case (the config: the mesh, ``configs/fast.yaml``'s stages and
backends, the prepared keyframes as ``npz`` field files; metrics, baseline and writing
``field.npz`` included, keyframe design excluded), its wall time, its exact peak RSS
(``wait4``), ``report.json``'s total and unaccounted time, the size of ``field.npz``,
and the **peak memory per face per frame** (the slope of peak RSS between the numbers of
frames on a mesh). ``PYTHONPATH`` is passed on, so the same script measures another
checkout (``PYTHONPATH=/path/to/other/checkout``).

Usage::

    python benchmarks/scaling.py
    python benchmarks/scaling.py --sizes small,medium --frames 10,50
    python benchmarks/scaling.py --mode run --sizes small,medium --out results/scaling-run.md
"""

from __future__ import annotations

import argparse
import datetime as dt
import itertools
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import cases
import harness

ROOT = Path(__file__).resolve().parents[1]
MESHES = {  # size → (sphere spec, torus spec)
    "small": ("icosphere:5", "torus:100"),  # 20,480 / 10,000 faces
    "medium": ("icosphere:6", "torus:316"),  # 81,920 / 99,856 faces
    "large": ("icosphere:8", "torus:1000"),  # 1,310,720 / 1,000,000 faces
}
KEYDIR = Path("/tmp/polarinterp-scaling-keys")
JSON_DEFAULT = "/tmp/scaling.jsonl"


def spec_for(mesh: str) -> cases.CaseSpec:
    """Keyframes: sphere 2 × +1 → 2 × +1 elsewhere; torus (+1, −1) → (+1, −1) elsewhere."""
    if mesh.startswith("icosphere"):
        return cases.CaseSpec(mesh, mesh, 1, {"auto": [(2, 1)]}, {"auto": [(2, 1)]})
    return cases.CaseSpec(mesh, mesh, 1, {"auto": [(1, 1), (1, -1)]}, {"auto": [(1, 1), (1, -1)]})


def key_path(mesh: str) -> Path:
    return KEYDIR / (mesh.replace(":", "_") + ".npz")


def prepare(mesh: str) -> None:
    """Design the two keyframes of ``mesh``; save their angles and, as field files for
    ``--mode run``, their vectors (own process)."""
    from polarinterp.io.field_npz import write_field_npz
    from polarinterp.mesh import TriMesh

    V, F = cases.load_mesh_arrays(mesh)
    m = TriMesh(V, F, source=mesh)
    keys = cases.make_keyframes(m, spec_for(mesh))
    KEYDIR.mkdir(parents=True, exist_ok=True)
    np.savez(key_path(mesh), a0=keys[0].angles, a1=keys[1].angles)
    for i, k in enumerate(keys):
        write_field_npz(field_path(mesh, i), k.N, k.vectors(m))


def field_path(mesh: str, i: int) -> Path:
    return KEYDIR / (mesh.replace(":", "_") + f".key{i}.npz")


#: The config whose ``stages`` and ``backends`` the ``--mode run`` cases use (``--choices``).
CHOICES = {"path": ROOT / "configs" / "fast.yaml"}


def run_config_text(mesh: str, n: int) -> str:
    """A ``polarinterp run`` config: ``mesh``, n frames, the ``--choices`` config's
    stages and backends (default ``configs/fast.yaml``)."""
    import yaml

    fast = yaml.safe_load(Path(CHOICES["path"]).read_text())
    cfg = {
        "mesh": mesh, "N": 1, "frames": n,
        "keyframes": [{"npz": str(field_path(mesh, 0))}, {"npz": str(field_path(mesh, 1))}],
        "stages": fast.get("stages", {}), "backends": fast.get("backends", {}),
    }  # fmt: skip
    return yaml.safe_dump(cfg, sort_keys=False)


def run_cli(mesh: str, n: int, timeout: float, rss_limit_mib: float) -> dict[str, Any]:
    """``polarinterp run`` of one case in a fresh process: wall, exact peak RSS, report."""
    work = Path(tempfile.mkdtemp(prefix="polarinterp-scaling-"))
    try:
        cfg = work / "case.yaml"
        cfg.write_text(run_config_text(mesh, n))
        out = work / "out"
        cmd = [sys.executable, "-m", "polarinterp", "run", str(cfg), "-o", str(out), "-q"]
        t0 = time.perf_counter()
        # cwd outside any checkout: `python -m` puts the cwd first on sys.path
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ), cwd=work)  # fmt: skip
        polled, why = 0.0, None
        while True:
            pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            polled = max(polled, _rss_mib(proc.pid))
            if polled > rss_limit_mib:
                why = f"killed: resident set above {rss_limit_mib:.0f} MiB"
            elif time.perf_counter() - t0 > timeout:
                why = f"killed: timeout after {timeout:.0f} s"
            if why:
                proc.kill()
                os.wait4(proc.pid, 0)
                return {"mesh": mesh, "n": n, "why": why}
            time.sleep(0.1)
        wall = time.perf_counter() - t0
        err = proc.stderr.read() if proc.stderr else ""
        if os.waitstatus_to_exitcode(status) != 0:
            tail = (err.strip().splitlines() or ["?"])[-1]
            return {"mesh": mesh, "n": n, "why": f"exit {status}: {tail}"}
        report = json.loads((out / "report.json").read_text())
        t = report["timings"]
        stages = {k: v["seconds"] for k, v in t["stages"].items()}
        big = max(stages, key=lambda k: stages[k]) if stages else "-"
        return {
            "mesh": mesh, "n": n, "F": report["mesh"]["n_faces"], "V": report["mesh"]["n_vertices"],
            "wall": wall, "total": t["total"], "unaccounted": t.get("unaccounted"),
            "largest": big, "largest_s": stages.get(big, 0.0),
            "peak_rss_mib": ru.ru_maxrss / 1024.0,  # KiB on Linux
            "report_peak_mib": (report.get("memory", {}).get("peak_rss_bytes") or 0) / 2**20,
            "field_mib": (out / "field.npz").stat().st_size / 2**20,
            "code": os.environ.get("PYTHONPATH") or "this checkout",
        }  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _rel(p: Path | str) -> str:
    try:
        return str(Path(p).resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


def plot_run(rows: list[dict], out: Path) -> bool:
    """Wall time and peak RSS vs faces (one line per n and family), log-log; False
    without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for family, marker in (("icosphere", "o"), ("torus", "s")):
        fam = [r for r in rows if r["mesh"].startswith(family)]
        for n in sorted({r["n"] for r in fam}):
            pts = sorted((r["F"], r["wall"], r["peak_rss_mib"] / 1024) for r in fam if r["n"] == n)
            if pts:
                F = [p[0] for p in pts]
                axes[0].loglog(F, [p[1] for p in pts], marker=marker, label=f"{family}, n={n}")
                axes[1].loglog(F, [p[2] for p in pts], marker=marker, label=f"{family}, n={n}")
    axes[0].axhline(120, color="k", ls=":", lw=1, label="1M target: 120 s")
    axes[1].axhline(8 * 1e9 / 2**30, color="k", ls=":", lw=1, label="1M target: 8 GB")
    axes[0].set(xlabel="faces |F|", ylabel="wall (s)", title="polarinterp run: wall time")
    axes[1].set(xlabel="faces |F|", ylabel="peak RSS (GiB)", title="polarinterp run: peak RSS")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return True


def write_run_report(rows: list[dict], failed: list[dict], out: Path, extra: str | None) -> None:
    """The ``--mode run`` table and the marginal memory per face per frame."""
    lines = [
        "# Scaling of `polarinterp run`: wall time and peak memory vs faces and frames",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, 2 cores (shared "
        "with other work). Command: `python benchmarks/scaling.py --mode run`. One fresh "
        "process per case: `polarinterp run CONFIG -o OUT` (stages and backends of "
        f"`{_rel(CHOICES['path'])}`, N = 1, keyframes prepared beforehand and read as field files: "
        "keyframe design excluded; metrics, baseline and writing included). Peak RSS: the "
        "process's exact high-water mark (`wait4`). Code: "
        f"{', '.join(sorted({r['code'] for r in rows})) or '-'}.",
        "",
        "| mesh | F | n | wall (s) | report total (s) | unaccounted (s) | largest stage | "
        "peak RSS (MiB) | field.npz (MiB) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["mesh"].split(":")[0], r["F"], r["n"])):
        un = r["unaccounted"]
        lines.append(
            f"| {r['mesh']} | {r['F']} | {r['n']} | {r['wall']:.2f} | {r['total']:.2f} | "
            f"{'-' if un is None else f'{un:.2f}'} | {r['largest']} ({r['largest_s']:.2f} s) | "
            f"{r['peak_rss_mib']:.0f} | {r['field_mib']:.0f} |"
        )
    lines += ["", "Peak memory per face per frame (slope of peak RSS between the numbers of "
              "frames of a mesh):", ""]  # fmt: skip
    for mesh in sorted({r["mesh"] for r in rows}):
        rs = sorted((r for r in rows if r["mesh"] == mesh), key=lambda r: r["n"])
        for a, b in itertools.pairwise(rs):
            per = (b["peak_rss_mib"] - a["peak_rss_mib"]) * 2**20 / ((b["n"] - a["n"]) * b["F"])
            lines.append(f"- {mesh} ({b['F']} faces), n = {a['n']} → {b['n']}: "
                         f"{per:.1f} B per face per frame")  # fmt: skip
    if failed:
        lines += ["", "Did not finish:", ""]
        lines += [f"- {f['mesh']}, n = {f['n']}: {f['why']}" for f in failed]
    png = out.with_suffix(".png")
    if rows and plot_run(rows, png):
        lines += ["", f"![wall time and peak RSS vs faces]({png.name})"]
    if extra and Path(extra).exists():
        lines += ["", Path(extra).read_text().rstrip()]
    out.write_text("\n".join(lines) + "\n")


def run_case(mesh: str, n: int) -> dict[str, Any]:
    """One timed run (after a warm-up on a tiny mesh) of ``mesh`` with ``n`` frames."""
    from polarinterp.field import NRoSyField

    warm = harness.make_case(spec_for("icosphere:3"), "fast", 4)
    harness.run_once(warm)
    del warm
    spec = spec_for(mesh)
    V, F = cases.load_mesh_arrays(mesh)
    with np.load(key_path(mesh)) as z:
        ones = np.ones(F.shape[0])
        keys = [NRoSyField(1, z["a0"], ones), NRoSyField(1, z["a1"], ones)]
    case = harness.make_case(spec, "fast", n, keyframes=keys, arrays=(V, F))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    r = harness.run_once(case)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "mesh": mesh, "n": n, "F": int(F.shape[0]), "V": int(V.shape[0]),
        "total": r["total"], "cols": r["cols"], "rss_before_mib": rss0, "peak_rss_mib": rss1,
    }  # fmt: skip


def _rss_mib(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError):
        pass
    return 0.0


def child(args: list[str], timeout: float, rss_limit_mib: float) -> dict[str, Any]:
    """Run ``scaling.py ARGS`` bounded in time and resident memory."""
    cmd = [sys.executable, __file__, *args]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = 0.0
    why = None
    while proc.poll() is None:
        peak = max(peak, _rss_mib(proc.pid))
        if peak > rss_limit_mib:
            why = f"killed: resident set above {rss_limit_mib:.0f} MiB"
        elif time.perf_counter() - t0 > timeout:
            why = f"killed: timeout after {timeout:.0f} s"
        if why:
            proc.kill()
            proc.wait()
            return {"why": why, "wall": time.perf_counter() - t0, "polled_peak_mib": peak}
        time.sleep(0.2)
    out, err = proc.communicate()
    if proc.returncode != 0:
        tail = (err.strip().splitlines() or ["?"])[-1]
        return {"why": f"exit {proc.returncode}: {tail}", "wall": time.perf_counter() - t0}
    r = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
    r["wall"] = time.perf_counter() - t0
    r["polled_peak_mib"] = peak
    return r


def fit_slope(x: list[float], y: list[float]) -> float | None:
    """Least-squares slope of log y vs log x (None for fewer than two points)."""
    if len(x) < 2:
        return None
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def plot(rows: list[dict], out: Path) -> list[str]:
    """Log-log time vs faces (per n) and vs frames (per mesh), fitted slopes in legends."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ["(matplotlib is not installed: `pip install -e '.[bench]'` for the plot)"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    notes = []
    for family, marker in (("icosphere", "o"), ("torus", "s")):
        fam = [r for r in rows if r["mesh"].startswith(family)]
        for n in sorted({r["n"] for r in fam}):
            pts = sorted((r["F"], r["total"]) for r in fam if r["n"] == n)
            s = fit_slope([p[0] for p in pts], [p[1] for p in pts])
            if pts:
                lab = f"{family}, n={n}" + (f": slope {s:.2f}" if s is not None else "")
                axes[0].loglog(*zip(*pts, strict=True), marker=marker, ls="-", label=lab)
            if s is not None:
                notes.append(f"time vs faces, {family}, n = {n}: slope {s:.2f}")
        sizes = {r["mesh"]: r["F"] for r in fam}
        for mesh in sorted(sizes, key=sizes.get):
            pts = sorted((r["n"], r["total"]) for r in fam if r["mesh"] == mesh)
            s = fit_slope([p[0] for p in pts], [p[1] for p in pts])
            F = sizes[mesh]
            if pts:
                lab = f"{mesh} ({F} F)" + (f": slope {s:.2f}" if s is not None else "")
                axes[1].loglog(*zip(*pts, strict=True), marker=marker, ls="-", label=lab)
            if s is not None:
                notes.append(f"time vs frames, {mesh} ({F} faces): slope {s:.2f}")
    axes[0].set(xlabel="faces |F|", ylabel="total time (s)", title="time vs faces")
    axes[1].set(xlabel="frames n", ylabel="total time (s)", title="time vs frames")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return notes


def write_report(rows: list[dict], failed: list[dict], out: Path, png: Path, notes: list[str],
                 extra: str | None) -> None:  # fmt: skip
    lines = [
        "# Scaling benchmark: time and peak memory vs faces and frames",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, 2 cores "
        "(shared with other work). Command: `python benchmarks/scaling.py`. Stages: "
        "`configs/fast.yaml`; N = 1; one process per case, one timed run after a warm-up on "
        "a tiny mesh; total = fresh mesh + operators + geodesics + every stage (keyframe "
        "design excluded). Peak RSS = the process's high-water mark (including the loaded "
        "mesh arrays, keyframes and imports, ≈ `RSS before`).",
        "",
        "| mesh | F | n | total (s) | largest column | RSS before (MiB) | peak RSS (MiB) | "
        "(peak − before) / ((n+1)·F) (B) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["mesh"].split(":")[0], r["F"], r["n"])):
        c = r["cols"]
        big = max(c, key=lambda k: c[k])
        per = (r["peak_rss_mib"] - r["rss_before_mib"]) * 2**20 / ((r["n"] + 1) * r["F"])
        lines.append(
            f"| {r['mesh']} | {r['F']} | {r['n']} | {r['total']:.2f} | {big} "
            f"({100 * c[big] / r['total']:.0f} %) | {r['rss_before_mib']:.0f} | "
            f"{r['peak_rss_mib']:.0f} | {per:.0f} |"
        )
    lines += ["", "Marginal memory per frame (slope of peak RSS between the smallest and largest n "
              "that finished on a mesh, per face and frame):", ""]  # fmt: skip
    for mesh in sorted({r["mesh"] for r in rows}):
        rs = sorted((r for r in rows if r["mesh"] == mesh), key=lambda r: r["n"])
        if len(rs) >= 2:
            a, b = rs[0], rs[-1]
            per = (b["peak_rss_mib"] - a["peak_rss_mib"]) * 2**20 / ((b["n"] - a["n"]) * b["F"])
            lines.append(f"- {mesh} ({b['F']} faces), n = {a['n']} → {b['n']}: "
                         f"{per:.0f} B per face per frame ({per / 8:.1f} float64)")  # fmt: skip
    if failed:
        lines += ["", "Did not finish:", ""]
        lines += [f"- {f['mesh']}, n = {f['n']}: {f['why']}" for f in failed]
    lines += ["", f"![time vs faces and frames]({png.name})", ""]
    lines += [f"- {s}" for s in notes]
    if extra and Path(extra).exists():
        lines += ["", Path(extra).read_text().rstrip()]
    out.write_text("\n".join(lines) + "\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("stages", "run"), default="stages",
                    help="stages: run_stages in-process per case (per-stage columns); "
                    "run: `polarinterp run` per case (the whole run)")
    ap.add_argument("--sizes", default="small,medium,large")
    ap.add_argument("--frames", default="10,50,200")
    ap.add_argument("--timeout", type=float, default=420.0)
    ap.add_argument("--rss-limit", type=float, default=14000.0, help="MiB")
    ap.add_argument("--stop-at", default=None, help="HH:MM (UTC): skip cases after it")
    ap.add_argument("--skip", default="", help="MESH[,MESH]: record as not run (with --why)")
    ap.add_argument("--why", default="skipped", help="reason recorded for --skip")
    ap.add_argument("--json", default=JSON_DEFAULT)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--notes", default=None, help="markdown appended to the report")
    ap.add_argument("--choices", default=str(CHOICES["path"]),
                    help="--mode run: the config whose stages and backends the cases use")
    ap.add_argument("--families", default="icosphere,torus",
                    help="mesh families to run (icosphere, torus)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/scaling.md"))
    ap.add_argument("--prepare", help=argparse.SUPPRESS)
    ap.add_argument("--case", help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.prepare:
        prepare(args.prepare)
        return 0
    if args.case:
        print(json.dumps(run_case(args.case, args.n)))
        return 0
    stop = None
    if args.stop_at:
        h, m = map(int, args.stop_at.split(":"))
        stop = dt.datetime.now(dt.timezone.utc).replace(hour=h, minute=m, second=0)
    sizes = args.sizes.split(",")
    frames = [int(x) for x in args.frames.split(",")]
    # cheap cases first, the largest (1M × 200) last
    CHOICES["path"] = Path(args.choices)
    fams = args.families.split(",")
    plan = [(MESHES[s][i], n) for s in sizes for n in frames for i in (0, 1)
            if MESHES[s][i].split(":")[0] in fams]  # fmt: skip
    jpath = Path(args.json if args.mode == "stages" or args.json != JSON_DEFAULT
                 else JSON_DEFAULT.replace(".jsonl", "-run.jsonl"))  # fmt: skip
    done: dict[tuple[str, int], dict] = {}
    if args.resume and jpath.exists():
        for line in jpath.read_text().splitlines():
            r = json.loads(line)
            done[(r["mesh"], r["n"])] = r
    rows, failed = [], []
    prepared: set[str] = set()
    out, png = Path(args.out), Path(args.out).with_suffix(".png")
    for mesh, n in plan:
        r = done.get((mesh, n))
        if r is None:
            if mesh in args.skip.split(","):
                r = {"mesh": mesh, "n": n, "why": f"not run ({args.why})"}
            elif stop is not None and dt.datetime.now(dt.timezone.utc) >= stop:
                why = f"not run (time budget, --stop-at {args.stop_at})"
                r = {"mesh": mesh, "n": n, "why": why}
            else:
                have = key_path(mesh).exists() and field_path(mesh, 1).exists()
                if mesh not in prepared and not have:
                    p = child(["--prepare", mesh], args.timeout, args.rss_limit)
                    if "why" in p:
                        r = {"mesh": mesh, "n": n, "why": f"keyframe design failed: {p['why']}"}
                prepared.add(mesh)
                if r is None and args.mode == "run":
                    r = run_cli(mesh, n, args.timeout, args.rss_limit)
                elif r is None:
                    r = child(["--case", mesh, "--n", str(n)], args.timeout, args.rss_limit)
                    r.setdefault("mesh", mesh)
                    r.setdefault("n", n)
            if not r["why"].startswith("not run") if "why" in r else True:
                with jpath.open("a") as fh:
                    fh.write(json.dumps(r) + "\n")
        if "why" in r:
            failed.append(r)
            print(f"{mesh} n={n}: {r['why']}", flush=True)
        else:
            rows.append(r)
            print(f"{mesh} n={n}: |F|={r['F']} total={r['total']:.2f}s "
                  f"peak={r['peak_rss_mib']:.0f} MiB", flush=True)  # fmt: skip
        if args.mode == "run":
            write_run_report(rows, failed, out, args.notes)
            continue
        notes = plot(rows, png) if rows else []
        write_report(rows, failed, out, png, notes, args.notes)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
