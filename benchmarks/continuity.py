"""Benchmark: continuity in time (spike ratio, total variation, stability in n).

Three parts, all with the default stage choices unless stated:

1. the two reported cases (hole3 with 40 frames; the built-in torus, N = 4, smoothest
   keyframes), with ``generator_changes`` ``jump`` (default) and ``pair``, and with the
   former default splatting (no sub-edge motion, every stack spread);
2. random keyframe pairs (``polarinterp.testing.keyframes``): smoothest fields with random
   constraints and prescribed singularities at random well-separated vertices, on the
   built-in torus, genus2, genus3 and (when ``../shared`` exists) hole3, torus.obj and
   rockerarm.obj, N ∈ {1, 2, 4}, n ∈ {10, 40}; polar beside the linear baseline;
3. stability (Fig. 10): n = 10, 20, 40, 80 — total variation, and the mean angle
   difference of frames at the same t (t = 0.2, 0.4, 0.6, 0.8).

Writes ``benchmarks/results/continuity.md`` and ``continuity.png`` (per-step change,
polar vs linear, three meshes).

Usage::

    python benchmarks/continuity.py            # everything (~5 min on 2 cores)
    python benchmarks/continuity.py --quick    # built-in meshes, one seed
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: ``$POLARINTERP_SHARED/meshes`` or ``<repo>/../shared/meshes`` (as the tests).
SHARED = (
    Path(os.environ["POLARINTERP_SHARED"]) / "meshes"
    if os.environ.get("POLARINTERP_SHARED")
    else ROOT.parent / "shared" / "meshes"
)
RESULTS = ROOT / "benchmarks" / "results"
BUILTIN = ["torus", "genus2", "genus3"]
SHARED_MESHES = ["hole3.off", "torus.obj", "rockerarm.obj"]
ISSUE_TORUS = [
    {"design": {"method": "smoothest", "constraints": [{"face": 0, "angle": 0.0}]}},
    {
        "design": {
            "method": "smoothest",
            "constraints": [{"face": 7, "angle": 1.0}, {"face": 300, "angle": 0.3}],
        }
    },
]
SPLATTING = {
    "default (jump)": {},
    "pair": {"generator_changes": "pair"},
    "former splatting (no sub-edge, spread: true, pace: arc)": {"sub_edge": False, "spread": True,
                                                                "pace": "arc"},
}


def run(data: dict[str, Any], baseline: bool = False) -> Any:
    """``run_config`` of a config mapping."""
    from polarinterp.config.load import parse_config
    from polarinterp.run.runner import run_config

    return run_config(parse_config(data), baseline=baseline)


def with_splatter(data: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """``data`` with the splatter's options replaced."""
    if not options:
        return data
    stages = dict(data.get("stages", {}))
    stages["splatter"] = {"name": "geodesic", "options": options}
    return dict(data, stages=stages)


def reported_cases() -> list[tuple[str, dict[str, Any]]]:
    """The reported cases as config mappings (hole3 only with ``../shared``)."""
    import yaml

    out = [("built-in torus, N=4, smoothest", {"mesh": "torus", "N": 4, "frames": 40,
                                               "keyframes": ISSUE_TORUS})]
    if (SHARED / "hole3.off").exists():
        data = yaml.safe_load((ROOT / "configs" / "hole3.yaml").read_text())
        data.update(mesh=str(SHARED / "hole3.off"), frames=40)
        out.insert(0, ("hole3 (configs/hole3.yaml)", data))
    return out


def random_case(mesh: Any, spec: str, N: int, n: int, kind: str, seed: int) -> dict[str, Any]:
    """A random keyframe pair as a config mapping."""
    from polarinterp.testing.keyframes import random_keyframe

    rng = np.random.default_rng(seed)
    kfs = [random_keyframe(mesh, N, kind, rng) for _ in range(2)]
    return {"mesh": spec, "N": N, "frames": n, "keyframes": kfs, "seed": seed}


def sweep(specs: list[str], seeds: int) -> list[dict[str, Any]]:
    """Part 2: one row per run."""
    from polarinterp.mesh import TriMesh

    rows = []
    for spec in specs:
        mesh = TriMesh.load(spec)
        for N in (1, 2, 4):
            for n in (10, 40):
                for kind in ("smoothest", "prescribed"):
                    for seed in range(seeds):
                        row = {"mesh": Path(spec).name, "N": N, "n": n, "kind": kind,
                               "seed": seed}
                        t = time.perf_counter()
                        try:
                            res = run(random_case(mesh, spec, N, n, kind, seed), baseline=True)
                        except Exception as exc:  # a design the mesh refuses: a row
                            row["error"] = f"{type(exc).__name__}: {str(exc)[:90]}"
                            rows.append(row)
                            print(row, flush=True)
                            continue
                        m, b = res.metrics, res.baseline[0]
                        row.update(
                            seconds=time.perf_counter() - t,
                            spike=m["spike_ratio"],
                            spike_all=m["spike_ratio_all"],
                            forced=len(m["forced_generator_changes"]),
                            match=m["singularities_match"],
                            tv=m["total_variation"],
                            bound=m["total_variation_lower_bound"],
                            linear_spike=b["spike_ratio"],
                            linear_tv=b["total_variation"],
                            pace=res.segments[0].statuses["splatter"].get("pace"),
                        )
                        rows.append(row)
                        print({k: (round(v, 3) if isinstance(v, float) else v)
                               for k, v in row.items()}, flush=True)
    return rows


def stability(cases: list[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Part 3: total variation and same-t agreement for n = 10, 20, 40, 80."""
    rows = []
    for name, data in cases:
        prev = None
        for n in (10, 20, 40, 80):
            res = run(dict(data, frames=n))
            N = res.N
            row = {"case": name, "n": n, "tv": res.metrics["total_variation"],
                   "bound": res.metrics["total_variation_lower_bound"],
                   "spike": res.metrics["spike_ratio"],
                   "forced": len(res.metrics["forced_generator_changes"])}
            if prev is not None:
                a, m = prev
                d = [
                    float(np.mean(np.abs(np.angle(np.exp(
                        1j * N * (res.angles[round(t * n)] - a[round(t * m)])))))) / N
                    for t in (0.2, 0.4, 0.6, 0.8)
                ]
                row["same_t"] = float(np.mean(d))
                row["same_t_max"] = float(np.max(d))
            prev = (res.angles, n)
            rows.append(row)
            print(row, flush=True)
    return rows


def plot(cases: list[tuple[str, dict[str, Any]]], path: Path) -> None:
    """Per-step change of polar and linear runs on three meshes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 4.0), squeeze=False)
    for ax, (name, data) in zip(axes[0], cases, strict=True):
        res = run(data, baseline=True)
        pair = run(with_splatter(data, SPLATTING["pair"]))
        polar = np.asarray(res.metrics["per_step_mean"])
        linear = np.asarray(res.baseline[0]["per_step_mean"])
        k = np.arange(polar.size)
        m = res.metrics
        ax.plot(k, polar, "o-", ms=3, label=f"polar, default (spike {m['spike_ratio']:.1f}"
                f" without the forced step, {m['spike_ratio_all']:.0f} with it)")
        ax.plot(k, pair.metrics["per_step_mean"], "^-", ms=3,
                label=f"polar, generator_changes: pair (spike {pair.metrics['spike_ratio']:.1f})")
        ax.plot(k, linear, "s-", ms=3, label=f"linear (spike {res.baseline[0]['spike_ratio']:.1f})")
        for fc in res.metrics["forced_generator_changes"]:
            ax.axvline(fc["frame"] - 1, color="0.7", lw=0.8, zorder=0)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("step k → k+1")
        ax.set_ylabel("mean angle change (rad)")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _fmt(x: Any, nd: int = 2) -> str:
    if isinstance(x, float):
        return "inf" if not np.isfinite(x) else f"{x:.{nd}f}"
    return str(x)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="built-in meshes, one seed")
    ap.add_argument("--out", type=Path, default=RESULTS / "continuity.md")
    args = ap.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)  # the plot is written there first
    t0 = time.perf_counter()
    have_shared = SHARED.is_dir() and not args.quick
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True, check=False).stdout.strip()
    lines = [
        "# Continuity in time",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}. Commit "
        f"{commit}. Command: `python benchmarks/continuity.py{' --quick' if args.quick else ''}`. "
        "Spike ratio = largest / median per-step mean angle change (steps with a forced "
        "generator change left out; `all`: every step); TV = total variation Σ s_k (rad), "
        "bound = mean |arg((z_n/z_0)^N)|/N (docs/continuity.md).",
        "",
        "## The reported cases (40 frames)",
        "",
        "| case | splatting | spike ratio | all steps | forced changes | TV | bound | match |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, data in reported_cases():
        for label, opts in SPLATTING.items():
            res = run(with_splatter(data, opts))
            m = res.metrics
            forced = ", ".join(f"{f['frame']}:{f['cycle']}:{f['amount']:+d}"
                               for f in m["forced_generator_changes"]) or "—"
            lines.append(f"| {name} | {label} | {_fmt(m['spike_ratio'])} | "
                         f"{_fmt(m['spike_ratio_all'])} | {forced} | "
                         f"{_fmt(m['total_variation'])} | "
                         f"{_fmt(m['total_variation_lower_bound'])} | "
                         f"{m['singularities_match']} |")
    lines += ["", "Forced changes are `frame:cycle:amount`. Before this work (main at "
              "611ac61) the same runs had spike ratios 22.5 (hole3) and 26.8 (torus).", ""]
    specs = list(BUILTIN) + ([str(SHARED / s) for s in SHARED_MESHES] if have_shared else [])
    rows = sweep(specs, 1 if args.quick else 2)
    lines += ["## Random keyframe pairs", "",
              "| mesh | runs | largest spike ratio | median spike ratio | runs > 3 | "
              "runs with forced changes | largest all-steps ratio | frames not as prescribed "
              "| linear: median spike ratio | median TV / bound (polar) | median TV / bound "
              "(linear) | runs by field pace | refused designs |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for mesh in dict.fromkeys(r["mesh"] for r in rows):
        ok = [r for r in rows if r["mesh"] == mesh and "error" not in r]
        err = [r for r in rows if r["mesh"] == mesh and "error" in r]
        if not ok:
            lines.append(f"| {mesh} | 0 | — | — | — | — | — | — | — | — | — | — | {len(err)} |")
            continue
        sp = np.array([r["spike"] for r in ok])
        lines.append(
            f"| {mesh} | {len(ok)} | {sp.max():.2f} | {np.median(sp):.2f} | "
            f"{int((sp > 3).sum())} | {sum(r['forced'] > 0 for r in ok)} | "
            f"{max(r['spike_all'] for r in ok):.1f} | {sum(not r['match'] for r in ok)} | "
            f"{np.median([r['linear_spike'] for r in ok]):.2f} | "
            f"{np.median([r['tv'] / r['bound'] for r in ok]):.2f} | "
            f"{np.median([r['linear_tv'] / r['bound'] for r in ok]):.2f} | "
            f"{sum(r['pace'] == 'field' for r in ok)} | {len(err)} |"
        )
    errors = sorted({r["error"] for r in rows if "error" in r})
    if errors:
        lines += ["", "Refused designs (keyframe design on that mesh, not the interpolation):", ""]
        lines += [f"* {e}" for e in errors]
    lines += ["", "Pace: what the travelling units covered at constant speed "
              "(`statuses.splatter.pace`: `field` within the splatter's budget of solves, "
              "else `arc`; docs/continuity.md, rule 5).", "",
              "Per run:", "", "| mesh | N | n | kind | seed | spike | all | forced | TV | "
              "bound | linear spike | linear TV | pace | s |", "|---|---|---|---|---|---|---|---|"
              "---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            continue
        lines.append(f"| {r['mesh']} | {r['N']} | {r['n']} | {r['kind']} | {r['seed']} | "
                     f"{r['spike']:.2f} | {r['spike_all']:.1f} | {r['forced']} | "
                     f"{r['tv']:.3f} | {r['bound']:.3f} | {_fmt(r['linear_spike'])} | "
                     f"{r['linear_tv']:.3f} | {r['pace']} | {r['seconds']:.1f} |")
    from polarinterp.mesh import TriMesh

    stab_cases = []
    for spec, N, kind, seed in (("genus2", 2, "smoothest", 1), ("genus2", 1, "prescribed", 0),
                                ("torus", 4, "smoothest", 0)):
        stab_cases.append((f"{spec}, N={N}, {kind}, seed {seed}",
                           random_case(TriMesh.load(spec), spec, N, 10, kind, seed)))
    stab_cases += [(n, dict(d, frames=10)) for n, d in reported_cases()]
    srows = stability(stab_cases)
    lines += ["", "## Stability (Fig. 10)", "",
              "TV change: relative to the previous n; same t: mean over t = 0.2, 0.4, 0.6, "
              "0.8 of the mean per-face angle difference to the previous n (rad).", "",
              "| case | n | TV | TV change | bound | same t (mean) | same t (max) | spike | "
              "forced |", "|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(srows):
        prev = srows[i - 1] if i and srows[i - 1]["case"] == r["case"] else None
        change = f"{100 * (r['tv'] / prev['tv'] - 1):+.1f} %" if prev else "—"
        lines.append(f"| {r['case']} | {r['n']} | {r['tv']:.3f} | {change} | {r['bound']:.3f} | "
                     f"{_fmt(r.get('same_t', '—'), 4)} | {_fmt(r.get('same_t_max', '—'), 4)} | "
                     f"{r['spike']:.2f} | {r['forced']} |")
    png = args.out.with_suffix(".png")
    plot_cases = [("built-in torus, N=4 (reported case)", reported_cases()[-1][1]),
                  ("genus2, N=2, smoothest",
                   random_case(TriMesh.load("genus2"), "genus2", 2, 40, "smoothest", 1))]
    if have_shared:
        plot_cases.append(("hole3 (reported case)", reported_cases()[0][1]))
    else:
        plot_cases.append(("genus3, N=1, prescribed",
                           random_case(TriMesh.load("genus3"), "genus3", 1, 40, "prescribed", 0)))
    plot(plot_cases, png)
    lines += ["", f"![per-step change, polar vs linear]({png.name})", "",
              "Grey lines: steps with a forced generator change (default `jump`).", "",
              f"Total time {time.perf_counter() - t0:.0f} s."]
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
