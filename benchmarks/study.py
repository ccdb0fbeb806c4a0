"""Benchmark: a 12-cell study on Dask against the same cells run one after another.

Part 1. A 12-cell study (``icosphere:5`` and ``torus:140``, about 20k faces each, × 3
Poisson backends × 2 matchers, n = 50,
one timed run per cell and no warm-up, so the study does exactly the runs
``polarinterp run`` does) three ways:

* ``polarinterp run CELL.yaml`` for each cell, one after another (a fresh process per
  cell, as a script looping over configs would), the time of all 12 processes;
* ``polarinterp study --workers 1`` and ``--workers 2`` (wall time of the whole command:
  cluster start, executors, every cell, tables, summary and plots);
* ``polarinterp study --sync`` (in-process, one after another, with the mesh cache).

Part 2. The per-cell overhead of the study machinery on tiny cells (``icosphere:1``,
n = 2: a few milliseconds of work each): ``(wall × workers − Σ run seconds) / cells``
from the first submission on (the cluster start and the executors' start-up are
reported on their own).

Writes ``benchmarks/results/study.md`` (``--out``). Takes about three minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "from polarinterp.cli import main; raise SystemExit(main())"]
SPHERE = [{"design": {"method": "prescribed",
                      "singularities": [{"vertex": v, "index": 1} for v in range(8)]}},
          {"design": {"method": "smoothest", "constraints": [{"face": 0, "angle": 1.0}]}}]
TORUS = [{"design": {"method": "prescribed",
                     "singularities": [{"vertex": 0, "index": 1}, {"vertex": 4935, "index": -1}]}},
         {"design": {"method": "smoothest"}}]


def twelve(frames: int = 50) -> dict:
    """The 12-cell study (2 meshes of ~20k faces × 3 Poisson backends × 2 matchers)."""
    return {
        "name": "bench12",
        "base": str(ROOT / "configs" / "fast.yaml"),
        "axes": {
            "N": [4],
            "frames": [frames],
            "mesh": {"values": ["icosphere:5", "torus:140"], "labels": ["sphere", "torus"]},
            "keyframes": {"values": [SPHERE, TORUS], "labels": ["sphere", "torus"]},
            "backends.poisson": ["cholespy", "scipy-metis", "scipy-direct"],
            "stages.matcher": {"values": [{"name": "lp", "backend": "highs-lp"}, "flow"],
                               "labels": ["lp", "flow"]},
        },
        "zip": [["mesh", "keyframes"]],
        "repeats": 1,
        "warmup": "none",
    }


def tiny(cells: int = 24) -> dict:
    """``cells`` tiny cells (icosphere:1, n = 2, distinct seeds)."""
    return {
        "name": "tiny",
        "base": {"mesh": "icosphere:1", "N": 4, "frames": 2, "keyframes": SPHERE,
                 "output": {"baseline": False}},
        "seeds": cells, "repeats": 1, "warmup": "none",
    }


def timed(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def study_stats(out: Path) -> dict:
    import pandas as pd

    df = pd.read_parquet(out / "results.parquet")
    return {"rows": len(df), "sum_total": float(df["seconds.total"].sum()),
            "ok": int((df["status"] == "ok").sum()), "workers": df["worker"].nunique(),
            "hits": int((df["mesh_cache"] == "hit").sum())}


def gaps(df) -> float:
    """Median time between the end of one run and the start of the next on one worker."""
    import pandas as pd

    out = []
    t0 = pd.to_datetime(df["started"])
    for _, g in df.assign(t0=t0).sort_values("t0").groupby("worker"):
        d = (g["t0"].shift(-1) - g["t0"]).dt.total_seconds() - g["seconds.total"]
        out += list(d.dropna())
    return float(pd.Series(out).median()) if out else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "study.md"))
    ap.add_argument("--frames", type=int, default=50)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="polarinterp-bench-study-"))
    path = tmp / "bench12.yaml"
    path.write_text(yaml.safe_dump(twelve(args.frames), sort_keys=False))
    from polarinterp.study import load_study, run_study

    study = load_study(path)
    assert len(study.cells) == 12
    configs = []
    for c in study.cells:
        p = tmp / f"cell{c.index}.yaml"
        p.write_text(c.yaml())
        configs.append(p)
    res: dict[str, float] = {}
    print("12 × polarinterp run …", flush=True)
    res["run"] = sum(timed([*CLI, "run", str(p), "-o", str(tmp / f"run{i}"), "-q"])
                     for i, p in enumerate(configs))
    stats = {}
    for mode, extra in (("sync", ["--sync"]), ("w1", ["--workers", "1"]),
                        ("w2", ["--workers", "2"])):
        print(f"study {mode} …", flush=True)
        out = tmp / f"study-{mode}"
        res[mode] = timed([*CLI, "study", str(path), "-o", str(out), "-q", *extra])
        stats[mode] = study_stats(out)
    # part 2: overhead on tiny cells, measured inside one process (cluster start apart)
    tpath = tmp / "tiny.yaml"
    tpath.write_text(yaml.safe_dump(tiny(), sort_keys=False))
    over = {}
    for mode, kw in (("sync", {"sync": True}), ("w2", {"workers": 2})):
        print(f"tiny {mode} …", flush=True)
        df = run_study(tpath, output=tmp / f"tiny-{mode}", **kw)
        st = df.attrs["study"]
        n = len(df)
        busy = float(df["seconds.total"].sum())
        starts = 0.0
        if "executor_startup_s" in df:
            starts = float(df.groupby("worker")["executor_startup_s"].first().sum())
        over[mode] = {"cells": n, "wall": st["wall_s"], "cluster": st["cluster_s"],
                      "busy": busy, "workers": st["workers"], "starts": starts,
                      "per_cell": (st["wall_s"] * st["workers"] - busy - starts) / n,
                      "gap": gaps(df)}
    lines = [
        "# Study benchmark: 12 cells on Dask vs one `polarinterp run` after another",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared with other work), "
        f"Python {platform.python_version()}; load average {load0:.1f} at the start, "
        f"{os.getloadavg()[0]:.1f} at the end (other work on the machine). Command: "
        "`python benchmarks/study.py`.",
        "",
        f"## 12 cells (icosphere:5 and torus:140, ~20k faces, × 3 Poisson backends × 2 "
        f"matchers, n = {args.frames})",
        "",
        "Each cell runs once (`repeats: 1`, `warmup: none`): the study does the same 12 runs "
        "as the 12 `polarinterp run` commands. Wall time of the whole command(s), seconds.",
        "",
        "| how | wall s | speed-up vs `polarinterp run` × 12 | Σ run seconds | mesh cache hits |",
        "|---|---|---|---|---|",
        f"| `polarinterp run` × 12, one after another | {res['run']:.1f} | 1 | — | — |",
    ]
    for mode, label in (("sync", "`polarinterp study --sync`"),
                        ("w1", "`polarinterp study --workers 1`"),
                        ("w2", "`polarinterp study --workers 2`")):
        s = stats[mode]
        lines.append(f"| {label} | {res[mode]:.1f} | {res['run'] / res[mode]:.2f}× "
                     f"| {s['sum_total']:.1f} | {s['hits']} / {s['rows']} |")
    lines += [
        "",
        "Where the time goes: every `polarinterp run` starts Python and imports the stack "
        "and builds its mesh; the study starts its cluster and one executor per worker "
        "once, runs the cells of one mesh and Poisson backend on the same worker (the "
        "second matcher finds the mesh prepared: the cache hits) and, with 2 workers, two "
        "cells at a time. The study's wall time includes writing the tables, summary.md "
        "and the plots. `--sync` runs in the driver process, whose BLAS threads are not "
        "pinned (its rows say `blas_threads` = unpinned): compare its Σ run seconds with "
        "`--workers 1`.",
        "",
        "## Per-cell overhead of the study machinery (tiny cells)",
        "",
        f"{over['w2']['cells']} cells on `icosphere:1`, n = 2 (distinct seeds), no baseline. "
        "Overhead per cell = (wall from the first submission × workers − Σ of the runs' own "
        "seconds − the executors' start-up) / cells, end to end (idle workers at the end "
        "count as overhead); gap = median time on one worker from the end of a run to the "
        "start of the next: resolving the cell on the worker and checking its fingerprint, "
        "its report and row, the executor round trip, Dask's dispatch of the next task.",
        "",
        "| how | cells | cluster start s | executor start s (Σ workers) | wall s | Σ run s "
        "| overhead per cell, end to end (ms) | gap between runs (ms) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for mode, label in (("sync", "in-process (`--sync`)"), ("w2", "2 Dask workers")):
        o = over[mode]
        lines.append(f"| {label} | {o['cells']} | {o['cluster']:.1f} | {o['starts']:.1f} "
                     f"| {o['wall']:.2f} | {o['busy']:.2f} | {1000 * o['per_cell']:.0f} "
                     f"| {1000 * o['gap']:.0f} |")
    lines.append("")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
