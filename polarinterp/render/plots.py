"""Plots of a run's ``report.json`` beside its pictures (matplotlib, Agg, no pyplot state).

``write_plots`` writes into ``DIR/plots/``:

* ``timings.png`` — wall time per pipeline stage (``timings.stages``, with the
  implementation's name), per setup step (``timings.setup``), start-up, the runner's glue,
  the output files and what is not itemised (the bars add up to the total in the title);
* ``angle_change.png`` — the mean per-face angle change (mod 2π/N) of every step
  ``k → k+1``, polar run (``metrics.per_step_mean``) against the linear baseline
  (``baseline[*].per_step_mean``, segments joined), maxima dashed (``per_step_max``);
* ``singularities.png`` — singular vertices per frame: the polar run's (prescribed,
  ``singularities.json``; they match the recomputed ones when
  ``metrics.singularities_match``) and the baseline's (``baseline[*].n_singularities``);
  frames where the baseline's topology equals neither keyframe's
  (``topology_changes``) are marked — its spurious singularities stand out.

A key that is absent (an older report, ``output.baseline: false``) leaves its curve or
plot out, with one line in ``notes`` saying which key and why.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.render.inputs import RenderInput

__all__ = ["baseline_series", "write_plots"]

POLAR_COLOR = "#1f4e79"
LINEAR_COLOR = "#d9822b"
SETUP_COLOR = "#9aa5b1"


def _figure(w: float = 7.0, h: float = 3.6) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, format="png", metadata={"Software": None})
    return path


def baseline_series(report: dict[str, Any], key: str) -> np.ndarray | None:
    """A per-frame (``n_singularities``) or per-step (``per_step_*``) baseline series.

    Segments are joined: per frame, a segment's first frame is the previous one's last.
    ``None`` when the report has no baseline or a segment lacks ``key``.
    """
    segs = report.get("baseline")
    if not isinstance(segs, list) or not segs:
        return None
    out: list[float] = []
    for j, seg in enumerate(segs):
        vals = seg.get(key) if isinstance(seg, dict) else None
        if not isinstance(vals, list):
            return None
        out += vals if (j == 0 or key != "n_singularities") else vals[1:]
    return np.asarray(out, dtype=float)


def timing_bars(t: dict[str, Any]) -> tuple[list[str], list[float], list[str]]:
    """Labels, seconds and colours of ``timings.png``'s bars from ``report["timings"]``:
    the stages, the setup steps, start-up, the runner's glue, the output files and what is
    not itemised — together ``t["total"]`` when the report itemises the whole run."""
    labels: list[str] = []
    secs: list[float] = []
    colors: list[str] = []
    for kind, v in t["stages"].items():
        if isinstance(v, dict) and isinstance(v.get("seconds"), (int, float)):
            labels.append(f"{kind} ({v.get('name', '?')})")
            secs.append(float(v["seconds"]))
            colors.append(POLAR_COLOR)
    for step, v in (t.get("setup") or {}).items():
        if isinstance(v, (int, float)):
            labels.append(f"setup: {step}")
            secs.append(float(v))
            colors.append(SETUP_COLOR)
    # the rest of the total, one bar each, so that the bars add up to the title's total
    for group, label in (("startup", "start-up (imports)"), ("runner", "runner (glue)"),
                         ("output", "output (files)")):  # fmt: skip
        entries = t.get(group)
        if isinstance(entries, dict):
            total_g = sum(float(v) for v in entries.values() if isinstance(v, (int, float)))
            labels.append(label)
            secs.append(total_g)
            colors.append(SETUP_COLOR)
    if isinstance(t.get("unaccounted"), (int, float)):
        labels.append("not itemised")
        secs.append(float(t["unaccounted"]))
        colors.append(SETUP_COLOR)
    return labels, secs, colors


def _timings(report: dict[str, Any], path: Path, notes: list[str]) -> Path | None:
    t = report.get("timings")
    if not isinstance(t, dict) or not isinstance(t.get("stages"), dict):
        notes.append("report.json has no 'timings.stages': timings.png not written")
        return None
    labels, secs, colors = timing_bars(t)
    fig = _figure(7.0, 0.28 * len(labels) + 1.2)
    ax = fig.add_subplot()
    y = np.arange(len(labels))[::-1]
    ax.barh(y, secs, color=colors)
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlabel("wall time (s)")
    total = t.get("total")
    ax.set_title(
        "time per stage" + (f" — total {total:.3g} s" if isinstance(total, (int, float)) else ""),
        fontsize=10,
    )
    for yy, s in zip(y, secs, strict=True):
        ax.text(s, yy, f" {s:.3g}", va="center", fontsize=7)
    ax.margins(x=0.15)
    return _save(fig, path)


def _angle_change(report: dict[str, Any], N: int, path: Path, notes: list[str]) -> Path | None:
    m = report.get("metrics") or {}
    polar = m.get("per_step_mean")
    if not isinstance(polar, list):
        notes.append("report.json has no 'metrics.per_step_mean': angle_change.png not written")
        return None
    fig = _figure()
    ax = fig.add_subplot()
    steps = np.arange(len(polar))
    ax.plot(steps, polar, color=POLAR_COLOR, lw=1.8, label="polar, mean")
    if isinstance(m.get("per_step_max"), list):
        ax.plot(steps, m["per_step_max"], color=POLAR_COLOR, lw=1, ls="--", label="polar, max")
    lin = baseline_series(report, "per_step_mean")
    if lin is None:
        notes.append(
            "report.json has no baseline per-step angle changes ('baseline' is null: "
            "output.baseline was false): angle_change.png shows the polar run only"
        )
    else:
        ax.plot(np.arange(len(lin)), lin, color=LINEAR_COLOR, lw=1.8, label="linear, mean")
        lmax = baseline_series(report, "per_step_max")
        if lmax is not None:
            ax.plot(
                np.arange(len(lmax)), lmax, color=LINEAR_COLOR, lw=1, ls="--", label="linear, max"
            )
    ax.set_xlabel("step k → k+1")
    ax.set_ylabel(f"angle change (rad, mod 2π/{N})")
    ax.set_title("per-step angle change: polar vs linear baseline", fontsize=10)
    ax.legend(fontsize=8)
    ax.set_ylim(bottom=0)
    return _save(fig, path)


def _singularities(inp: RenderInput, path: Path, notes: list[str]) -> Path:
    report = inp.report or {}
    n = inp.polar.n_frames
    polar = [len(inp.polar.singularities(inp.mesh, k)[0]) for k in range(n)]
    fig = _figure()
    ax = fig.add_subplot()
    frames = np.arange(n)
    ax.plot(frames, polar, color=POLAR_COLOR, lw=1.8, marker="o", ms=3, label="polar")
    lin = baseline_series(report, "n_singularities")
    if lin is None:
        notes.append(
            "report.json has no baseline singularity counts ('baseline' is null: "
            "output.baseline was false): singularities.png shows the polar run only"
        )
    else:
        ax.plot(
            np.arange(len(lin)),
            lin,
            color=LINEAR_COLOR,
            lw=1.8,
            marker="o",
            ms=3,
            label="linear baseline",
        )
        changes = sorted(
            {
                int(seg["first_frame"]) + int(c)
                for seg in report["baseline"]
                for c in seg.get("topology_changes", [])
                if "first_frame" in seg
            }
        )
        changes = [c for c in changes if c < len(lin)]
        if changes:
            ax.scatter(
                changes,
                lin[changes],
                s=40,
                facecolors="none",
                edgecolors="#b2182b",
                zorder=3,
                label="baseline: topology of neither keyframe",
            )
    ax.set_xlabel("frame")
    ax.set_ylabel("singular vertices")
    ax.set_title("singular vertices per frame", fontsize=10)
    ax.legend(fontsize=8)
    ax.set_ylim(bottom=0)
    return _save(fig, path)


def write_plots(
    inp: RenderInput, directory: str | Path, notes: list[str] | None = None
) -> list[Path]:
    """Write the plots of ``inp.report`` into ``directory`` (created).

    Parameters
    ----------
    inp : RenderInput
        With ``report`` (``load_run(..., report=True)``).
    directory : str or Path
    notes : list of str, optional
        Receives one line per plot or curve left out.

    Returns
    -------
    list of Path
    """
    notes = notes if notes is not None else []
    report = inp.report or {}
    d = Path(directory)
    d.mkdir(exist_ok=True)
    out = [
        _timings(report, d / "timings.png", notes),
        _angle_change(report, inp.polar.N, d / "angle_change.png", notes),
        _singularities(inp, d / "singularities.png", notes),
    ]
    return [p for p in out if p is not None]
