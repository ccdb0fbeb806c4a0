"""``summary.md`` of a study: per axis the medians, speed-ups, quality deltas and the winner.

Times are the median over a cell's timed runs of ``seconds.pipeline`` (the stages and
the runner's glue between them: what a solver choice changes; ``seconds.total`` adds
reading the mesh and keyframes, the metrics and the linear baseline) — *warm* when the
runs took their mesh from the worker's cache, and the *cold* run (the one that built
and prepared the mesh) reported next to it.

For a compared axis (``compare``), cells are paired with the reference cell that has the
same values on every other axis; a choice's speed-up is the geometric mean over its pairs
of ``reference time / choice time``, and it *keeps every quality metric* when in every
pair it ran, matched the prescribed singularities and held the index theorem wherever
the reference did, had no more mismatched frames, a keyframe error at most
:data:`KEYFRAME_TOL` above the reference's, and mean and max angle changes at most
:data:`SMOOTHNESS_RTOL` (relative) above. The fastest such choice is named.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from polarinterp.io.atomic import atomic_write_path
from polarinterp.study.load import Study

__all__ = ["KEYFRAME_TOL", "SMOOTHNESS_RTOL", "cell_table", "compare_axis", "write_summary"]

#: Keyframe error (rad) a choice may exceed the reference's by and still keep quality.
KEYFRAME_TOL = 1e-6
#: Relative increase of the mean / max angle change that still keeps quality.
SMOOTHNESS_RTOL = 0.01
TIME = "seconds.pipeline"


def _f(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int,)) and not isinstance(x, bool):
        return str(x)
    x = float(x)
    if x == 0:
        return "0"
    if abs(x) >= 100:
        return f"{x:.0f}"
    if abs(x) >= 1e-3:
        return f"{x:.{digits}g}" if abs(x) < 1 else f"{x:.{digits}f}".rstrip("0").rstrip(".")
    return f"{x:.2e}"


def cell_table(study: Study, df: Any) -> Any:
    """One row per cell: its values, status, warm and cold medians, quality, cache use."""
    import pandas as pd

    keys = [a.key for a in study.axes]
    out = []
    for c in study.cells:
        rows = df[df["fingerprint"] == c.fingerprint]
        rec: dict[str, Any] = {"cell": c.index, **c.values}
        if rows.empty:
            rec["status"] = "missing"
            out.append(rec)
            continue
        rec["status"] = rows["cell_status"].iloc[0]
        ok = rows[rows["status"] == "ok"]
        timed = ok[ok["timed"].astype(bool)]
        cold = ok[ok["phase"] == "cold"] if "phase" in ok else ok.iloc[:0]
        rec["time"] = float(timed[TIME].median()) if not timed.empty else math.nan
        rec["total"] = (float(timed["seconds.total"].median()) if not timed.empty
                        else math.nan)
        rec["cold"] = float(cold[TIME].iloc[0]) if not cold.empty else math.nan
        rec["phase"] = ",".join(sorted(set(timed["phase"].dropna()))) if "phase" in timed else ""
        rec["n_faces"] = int(ok["n_faces"].iloc[0]) if not ok.empty else None
        rec["peak_rss_mib"] = float(timed["peak_rss_mib"].max()) if not timed.empty else None
        rec["hits"] = int((ok.get("mesh_cache") == "hit").sum()) if "mesh_cache" in ok else 0
        if not timed.empty:
            first = timed.iloc[0]
            for k in ("singularities_match", "index_theorem"):
                rec[k] = bool(timed[k].astype(bool).all()) if k in timed else None
            for k in ("n_mismatched_frames", "keyframe_error", "mean_angle_change",
                      "max_angle_change", "linear.mean_angle_change", "matcher.objective"):
                rec[k] = first.get(k)
        failed = rows[rows["status"] != "ok"]
        if not failed.empty:  # the failure's own message, even after some runs went fine
            bad = failed.iloc[0]
            rec["error"] = f"{bad.get('error_type')}: {bad.get('error_message')}"
        if rec["status"] != "ok":  # a partial cell's median would compare the unequal
            rec["time"] = rec["total"] = math.nan
        out.append(rec)
    table = pd.DataFrame.from_records(out)
    for k in keys:
        if k not in table:
            table[k] = None
    return table


def _lost(c: Any, r: Any) -> tuple[str, float] | None:
    """The first quality metric cell ``c`` loses against reference cell ``r`` and how
    badly (``inf`` for a failure or a wrong singularity, else the relative excess), or
    ``None``.

    A smoothness loss between runs whose matchings have the same objective says so: an
    equally optimal plan (symmetric keyframes have several) is broken differently by
    another choice (other geodesics, another LP solver), and the metrics of the two
    valid interpolations differ.
    """
    inf = math.inf
    if c["status"] != "ok":
        return f"status {c['status']}", inf
    for k in ("singularities_match", "index_theorem"):
        if bool(r.get(k)) and not bool(c.get(k)):
            return k.replace("_", " "), inf
    if (c.get("n_mismatched_frames") or 0) > (r.get("n_mismatched_frames") or 0):
        return "more mismatched frames", inf
    if (c.get("keyframe_error") or 0.0) > (r.get("keyframe_error") or 0.0) + KEYFRAME_TOL:
        return "keyframe error", inf
    for k in ("mean_angle_change", "max_angle_change"):
        rv, cv = r.get(k), c.get(k)
        if rv is not None and cv is not None and cv > rv * (1 + SMOOTHNESS_RTOL) + 1e-12:
            excess = cv / rv - 1 if rv > 0 else inf
            more = f" +{100 * excess:.0f} %" if rv > 0 else ""
            ro, co = r.get("matcher.objective"), c.get("matcher.objective")
            tie = (isinstance(ro, float | int) and isinstance(co, float | int)
                   and abs(co - ro) <= 1e-9 * max(abs(ro), 1.0))  # fmt: skip
            note = " (the same matching objective: a tie between optimal plans)" if tie else ""
            return f"{k.replace('_', ' ')}{more}{note}", excess
    return None


def compare_axis(study: Study, table: Any, key: str) -> tuple[list[dict[str, Any]], str]:
    """Per value of axis ``key``: medians, paired speed-up and quality vs the reference.

    Returns
    -------
    rows : list of dict
    reference : str
        The reference label.
    """
    axis = study.axis(key)
    ref = study.reference.get(key, axis.labels[0])
    ref_col = axis.column(axis.labels.index(ref))
    others = [a.key for a in study.axes if a.key != key]

    def other_key(rec: Any) -> tuple[Any, ...]:
        return tuple(str(rec[k]) for k in others)

    refs = {other_key(r): r for _, r in table[table[key] == ref_col].iterrows()}
    out = []
    for i, label in enumerate(axis.labels):
        col = axis.column(i)
        mine = table[table[key] == col]
        ok = mine[mine["status"] == "ok"]
        ratios, keeps, dmean, pairs, worst = [], True, [], 0, None
        for _, c in mine.iterrows():
            r = refs.get(other_key(c))
            if r is None or r["status"] != "ok":
                continue
            pairs += 1
            lost = _lost(c, r)
            keeps &= lost is None
            if lost is not None and (worst is None or lost[1] > worst[1]):
                worst = lost  # the worst pair's loss (the first of equals)
            if c["status"] == "ok" and c["time"] > 0 and r["time"] > 0:
                ratios.append(r["time"] / c["time"])
            if c.get("mean_angle_change") is not None and r.get("mean_angle_change") is not None:
                dmean.append(c["mean_angle_change"] - r["mean_angle_change"])
        out.append({
            "label": label,
            "cells": len(mine),
            "ok": len(ok),
            "time": float(ok["time"].median()) if not ok.empty else math.nan,
            "cold": float(ok["cold"].median()) if not ok.empty else math.nan,
            "speedup": (math.exp(sum(math.log(x) for x in ratios) / len(ratios))
                        if ratios else math.nan),
            "pairs": pairs,
            "sing": (f"{int(ok['singularities_match'].astype(bool).sum())}/{len(ok)}"
                     if "singularities_match" in ok and not ok.empty else "—"),
            "mismatched": (int(ok["n_mismatched_frames"].fillna(0).sum())
                           if "n_mismatched_frames" in ok and not ok.empty else None),
            "kerr": (float(ok["keyframe_error"].max())
                     if "keyframe_error" in ok and not ok.empty else math.nan),
            "mean_change": (float(ok["mean_angle_change"].median())
                            if "mean_angle_change" in ok and not ok.empty else math.nan),
            "dmean": (sum(dmean) / len(dmean)) if dmean else math.nan,
            "keeps": bool(keeps and pairs > 0 and len(ok) == len(mine)),
            "why": (worst[0] if worst else None) or ("failed cells" if len(ok) < len(mine) else
                           "no paired cell" if pairs == 0 else None),
            "reference": label == ref,
        })
    return out, ref


def _axis_section(study: Study, table: Any, key: str) -> list[str]:
    rows, ref = compare_axis(study, table, key)
    lines = [
        f"## `{key}` (reference: `{ref}`)",
        "",
        "| choice | cells ok | median s (warm) | median s (cold) | speed-up vs ref "
        "| singularities match | mismatched frames | max keyframe error | median mean "
        "angle change | Δ vs ref | keeps quality |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        sp = "1 (ref)" if r["reference"] else (
            "—" if not math.isfinite(r["speedup"]) else f"{r['speedup']:.2f}×")
        lines.append(
            f"| `{r['label']}` | {r['ok']}/{r['cells']} | {_f(r['time'])} | {_f(r['cold'])} "
            f"| {sp} | {r['sing']} | {_f(r['mismatched'])} | {_f(r['kerr'])} "
            f"| {_f(r['mean_change'])} | {'—' if r['reference'] else _f(r['dmean'])} "
            f"| {'yes' if r['keeps'] else 'no: ' + str(r['why'])} |"
        )
    keepers = [r for r in rows if r["keeps"] and math.isfinite(r["time"])]
    lines.append("")
    if keepers:
        best = max(keepers, key=lambda r: 1.0 if r["reference"] else
                   (r["speedup"] if math.isfinite(r["speedup"]) else 0.0))  # fmt: skip
        sp = best["speedup"]
        lines.append(
            f"Fastest choice keeping every quality metric: **`{best['label']}`**"
            + ("" if best["reference"] or not math.isfinite(sp)
               else f" ({sp:.2f}× the reference's speed, over {best['pairs']} paired cells"
               + ("; less than 5 % apart: within timing noise" if sp < 1.05 else "") + ")")
            + "."
        )
    else:
        lines.append("No choice keeps every quality metric of the reference in every cell.")
    lines.append("")
    return lines


def _case_section(study: Study, table: Any, key: str) -> list[str]:
    axis = study.axis(key)
    group = next((g for g in study.model.zip if g[0] == key), [key])
    title = " + ".join(f"`{k}`" for k in group)
    lines = [f"## {title} (cases)", "", "| value | cells ok | faces | median s (warm) "
             "| median s (cold) | singularities match |", "|---|---|---|---|---|---|"]
    for i, label in enumerate(axis.labels):
        mine = table[table[key] == axis.column(i)]
        ok = mine[mine["status"] == "ok"]
        faces = sorted({int(x) for x in ok["n_faces"].dropna()}) if "n_faces" in ok else []
        sing = (f"{int(ok['singularities_match'].astype(bool).sum())}/{len(ok)}"
                if "singularities_match" in ok and not ok.empty else "—")
        lines.append(
            f"| `{label}` | {len(ok)}/{len(mine)} | {', '.join(map(str, faces)) or '—'} "
            f"| {_f(float(ok['time'].median()) if not ok.empty else math.nan)} "
            f"| {_f(float(ok['cold'].median()) if not ok.empty else math.nan)} | {sing} |"
        )
    return [*lines, ""]


def write_summary(study: Study, df: Any, directory: Path) -> Path:
    """Write ``summary.md`` (and the plots) into ``directory``; returns the summary's path."""
    from polarinterp.study.plots import write_plots

    table = cell_table(study, df)
    m = study.model
    first = df.iloc[0]
    n_ok = int((table["status"] == "ok").sum())
    failed = table[table["status"] != "ok"]
    lines = [
        f"# Study `{study.name}`",
        "",
        *( [m.description.strip(), ""] if m.description else [] ),
        f"{len(study.cells)} cells ({n_ok} ok, {len(failed)} not), {m.repeats} timed "
        f"run(s) each, warm-up: {m.warmup}, meshes cached per worker: {m.cache_meshes}"
        + (f", time limit {m.timeout_s:g} s per cell" if m.timeout_s else "")
        + (f"; {len(study.skipped)} cell(s) skipped (missing files)" if study.skipped else "")
        + ".",
        "",
        f"Machine: {first.get('cpu_model')}, {first.get('cpus')} cores, host "
        f"`{first.get('host')}`, Python {first.get('python')}, BLAS threads "
        f"{first.get('blas_threads')}; polarinterp {first.get('version.polarinterp')}, "
        f"numpy {first.get('version.numpy')}, scipy {first.get('version.scipy')}.",
        "",
        f"Times: median of `{TIME}` (stages + the runner's glue) over the timed runs; "
        "*warm* = mesh, operators, factorisations and geodesic preparation taken from the "
        "worker's cache, *cold* = the run that built them. Speed-ups are geometric means "
        "over cells paired with the reference on every other axis.",
        "",
    ]
    zipped_later = {k for g in m.zip for k in g[1:]}  # a zip group is shown once
    cases = [a.key for a in study.axes
             if a.key not in study.compare and a.key not in zipped_later]
    for key in study.compare:
        if len(study.axis(key).values) > 1:
            lines += _axis_section(study, table, key)
    for key in cases:
        if len(study.axis(key).values) > 1:
            lines += _case_section(study, table, key)
    if len(study.cells) <= 200:
        keys = [a.key for a in study.axes]
        lines += ["## Cells", "", "| cell | " + " | ".join(f"`{k}`" for k in keys)
                  + " | status | median s | cold s | mesh hits | singularities match "
                  "| peak MiB |", "|---" * (len(keys) + 7) + "|"]
        for _, r in table.iterrows():
            lines.append(
                f"| {r['cell']} | " + " | ".join(str(r[k]) for k in keys)
                + f" | {r['status']} | {_f(r.get('time'))} | {_f(r.get('cold'))} "
                f"| {_f(r.get('hits'))} | {_f(r.get('singularities_match'))} "
                f"| {_f(r.get('peak_rss_mib'))} |"
            )
        lines.append("")
    if not failed.empty:
        lines += ["## Cells that failed", ""]
        for _, r in failed.iterrows():
            c = study.cells[int(r["cell"])]
            lines.append(f"- cell {c.index} ({c.label()}): {r['status']} — {r.get('error')}")
        lines.append("")
    if study.skipped:
        lines += ["## Cells skipped", ""]
        lines += [f"- {', '.join(f'{k}={v}' for k, v in vals.items())}: {why}"
                  for vals, why in study.skipped]
        lines.append("")
    plots = write_plots(study, df, table, directory / "plots")
    if plots:
        lines += ["## Plots", ""]
        lines += [f"![{p.stem}](plots/{p.name})" for p in plots]
        lines.append("")
    path = directory / "summary.md"
    with atomic_write_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
