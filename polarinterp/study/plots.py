"""The study's plots (matplotlib, PNG), per compared axis.

* ``stages-<axis>.png`` — median seconds per stage (and the runner's glue), stacked, one
  bar per choice and mesh;
* ``scaling-<axis>.png`` — median time against mesh size (faces), one line per choice,
  log-log (when the study has meshes of more than one size);
* ``quality-<axis>.png`` — mean angle change between frames against median time, one
  marker per cell, filled where the prescribed singularities were matched in every frame.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from polarinterp.records import STAGE_KINDS
from polarinterp.study.load import Study

__all__ = ["write_plots"]

MAX_BARS = 60


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", key).strip("-")


def _axes_to_plot(study: Study) -> list[str]:
    keys = [k for k in study.compare if len(study.axis(k).values) > 1]
    if not keys:
        keys = [a.key for a in study.axes if len(a.values) > 1][:1]
    return keys


def _save(fig: Any, path: Path) -> Path:
    from polarinterp.io.atomic import atomic_write_path

    with atomic_write_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    return path


def write_plots(study: Study, df: Any, table: Any, directory: Path) -> list[Path]:
    """Write the plots of every compared axis; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = df[(df["status"] == "ok") & df["timed"].astype(bool)]
    if ok.empty:
        return []
    directory.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    axes = {a.key for a in study.axes}
    for key in _axes_to_plot(study):
        axis = study.axis(key)
        # the study's labels name the meshes when it has a mesh axis (as in its tables)
        mesh_key = "mesh" if "mesh" in axes and key != "mesh" and "mesh" in ok else "mesh_source"
        cols = [f"seconds.{k}" for k in STAGE_KINDS if f"seconds.{k}" in ok] + ["seconds.glue"]
        med = ok.groupby([key, mesh_key], sort=False)[cols].median()
        med = med.iloc[:MAX_BARS]
        fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(med) + 2), 4.5))
        bottom = None
        for col in cols:
            vals = med[col].to_numpy()
            ax.bar(range(len(med)), vals, bottom=bottom,
                   label=col.removeprefix("seconds."))
            bottom = vals if bottom is None else bottom + vals
        ax.set_xticks(range(len(med)))
        ax.set_xticklabels([f"{a}\n{Path(str(m)).stem}" for a, m in med.index],
                           rotation=60, ha="right", fontsize=7)
        ax.set_ylabel("median seconds (warm)")
        ax.set_title(f"{study.name}: stages by {key}")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        written.append(_save(fig, directory / f"stages-{_slug(key)}.png"))
        plt.close(fig)
        okc = table[table["status"] == "ok"]
        if okc["n_faces"].nunique() > 1:
            fig, ax = plt.subplots(figsize=(6, 4.5))
            for i, label in enumerate(axis.labels):
                mine = okc[okc[key] == axis.column(i)]
                pts = mine.groupby("n_faces")["time"].median().sort_index()
                if not pts.empty:
                    ax.plot(pts.index, pts.to_numpy(), marker="o", label=label)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("faces")
            ax.set_ylabel("median seconds (warm)")
            ax.set_title(f"{study.name}: time against mesh size by {key}")
            ax.legend(fontsize=7)
            written.append(_save(fig, directory / f"scaling-{_slug(key)}.png"))
            plt.close(fig)
        if "mean_angle_change" in okc:
            fig, ax = plt.subplots(figsize=(6, 4.5))
            for i, label in enumerate(axis.labels):
                mine = okc[okc[key] == axis.column(i)]
                if mine.empty:
                    continue
                match = mine["singularities_match"].astype(bool)
                line = ax.scatter(mine["time"][match], mine["mean_angle_change"][match],
                                  label=label)
                ax.scatter(mine["time"][~match], mine["mean_angle_change"][~match],
                           facecolors="none", edgecolors=line.get_facecolor())
            ax.set_xscale("log")
            ax.set_xlabel("median seconds (warm)")
            ax.set_ylabel("mean angle change between frames (rad)")
            ax.set_title(f"{study.name}: quality against time by {key} "
                         "(hollow: singularities not matched)", fontsize=9)
            ax.legend(fontsize=7)
            written.append(_save(fig, directory / f"quality-{_slug(key)}.png"))
            plt.close(fig)
    return written
