"""The checks of a study file that are not the run-config schema's.

:class:`Collector` gathers issues (a cell's issue once, with the first cell that had it
and how many more); :func:`load_bases` reads the base config(s) with their paths made
absolute; :func:`check_structure` checks the axis keys against the run-config schema and
``zip``, ``exclude``, ``reference`` and ``compare`` against the axes; :func:`attribute`
reports a cell's config issue at the axis value that set the key (``axes.KEY[i]``), or
at the base config.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from polarinterp.config.errors import ConfigIssue
from polarinterp.registry import choose_one_of
from polarinterp.study.expand import Axis, factors
from polarinterp.study.keys import KeyPathError, absolute_paths, check_key, expand_vars
from polarinterp.study.model import MAX_CELLS, StudyModel

__all__ = ["Collector", "attribute", "cell_files", "check_structure", "load_bases", "read_yaml"]


def read_yaml(path: Path, label: str, where: str, issues: list[ConfigIssue]) -> Any:
    """The parsed YAML of ``path`` through the project's one strict loader
    (:func:`polarinterp.config.yaml_io.load_yaml_file`: a regular file of a sane size,
    UTF-8, no duplicate keys); an unreadable file is an issue at ``where`` (→ ``None``)."""
    from polarinterp.config.errors import ConfigValidationError
    from polarinterp.config.yaml_io import load_yaml_file

    try:
        return load_yaml_file(path)
    except ConfigValidationError as err:
        for issue in err.issues:
            msg = issue.message
            issues.append(ConfigIssue(label, where, msg if str(path) in msg else f"{path}: {msg}"))
    return None


class Collector:
    """Issues of a study, cell issues deduplicated across cells."""

    def __init__(self, source: str | None) -> None:
        self.source = source
        self.items: list[ConfigIssue] = []
        self._cells: dict[tuple[str, str, str | None], list[str]] = {}

    def add(self, path: str, message: str, suggestion: str | None = None) -> None:
        self.items.append(ConfigIssue(self.source, path, message, suggestion))

    def cell(self, path: str, message: str, suggestion: str | None, cell: str) -> None:
        key = (path, message, suggestion)
        if key not in self._cells:
            self._cells[key] = []
        self._cells[key].append(cell)

    def issues(self) -> list[ConfigIssue]:
        out = list(self.items)
        for (path, message, suggestion), cells in self._cells.items():
            n = len(cells) - 1
            more = f"; and {n} more cell{'s' if n > 1 else ''}" if n else ""
            out.append(ConfigIssue(
                self.source, path, f"{message} (cell {cells[0]}{more})", suggestion
            ))
        return out


def load_bases(
    model: StudyModel, col: Collector, base_dir: Path
) -> tuple[list[Any], str | None]:
    """The base config mapping(s), paths absolute; one per value of a ``base`` axis."""
    if "base" in model.axes and model.base is not None:
        col.add("base", "give 'base' either at the top or as an axis, not both")
    specs: list[tuple[str, Any]]
    if "base" in model.axes:
        values, _ = model.axis_values("base")
        specs = [(f"axes.base[{i}]", v) for i, v in enumerate(values)]
    else:
        specs = [("base", model.base if model.base is not None else {})]
    out: list[Any] = []
    base_file = None
    for where, spec in specs:
        if isinstance(spec, str):
            p = Path(expand_vars(spec)).expanduser()
            p = p if p.is_absolute() else base_dir / p
            base_file = spec
            n_before = len(col.items)
            data = read_yaml(p, col.source or "<study>", where, col.items)
            if len(col.items) > n_before:
                out.append(None)
                continue
            if data is None:
                data = {}
            if not isinstance(data, Mapping):
                col.add(where, f"{p}: a run config must be a mapping, not {type(data).__name__}")
                out.append(None)
                continue
            out.append(absolute_paths(dict(data), p.resolve().parent))
        elif isinstance(spec, Mapping):
            out.append(absolute_paths(dict(spec), base_dir))
        else:
            col.add(where, f"a base config is a path or a mapping, not {type(spec).__name__}")
            out.append(None)
    return out, (base_file if len(specs) == 1 else None)


def check_structure(
    model: StudyModel, axes: list[Axis], col: Collector
) -> tuple[set[str], list[dict[str, Any]] | None]:
    """Axis keys, ``zip``, ``exclude``, ``reference``, ``compare``.

    Returns
    -------
    bad : set of str
        Axes whose key is not a run-config key (left out of the cells).
    exclude : list of dict or None
        The valid ``exclude`` rules; ``None`` when the cells are not well defined (a
        ``zip`` or ``seeds`` problem).
    """
    bad: set[str] = set()
    fatal = False
    keys = [a.key for a in axes]
    by_key = {a.key: a for a in axes}
    if model.seeds is not None and "seed" in model.axes:
        col.add("seeds", "'seed' is an axis already", "give seeds either way, not both")
        fatal = True
    for a in axes:
        if a.key == "base" or (a.key == "seed" and model.seeds is not None):
            continue
        try:
            check_key(a.key)
        except KeyPathError as err:
            col.add(f"axes.{a.key}", str(err), err.suggestion)
            bad.add(a.key)
    seen: dict[str, int] = {}
    n_before = len(col.items)
    for g, group in enumerate(model.zip):
        for j, k in enumerate(group):
            if k not in by_key:
                col.add(f"zip[{g}][{j}]", f"'{k}' is not an axis", choose_one_of(k, keys))
            elif k in seen:
                col.add(f"zip[{g}][{j}]", f"axis '{k}' is in zip[{seen[k]}] already")
            else:
                seen[k] = g
        lengths = {by_key[k].key: len(by_key[k].values) for k in group if k in by_key}
        if len(set(lengths.values())) > 1:
            col.add(f"zip[{g}]", "zipped axes must have equal lengths (got "
                    + ", ".join(f"{k}: {n}" for k, n in lengths.items()) + ")")
    fatal = fatal or len(col.items) > n_before
    rules = []
    for i, rule in enumerate(model.exclude):
        if not rule:
            col.add(f"exclude[{i}]", "an empty rule would drop every cell")
            continue
        if all(k in by_key for k in rule):
            rules.append(rule)
        for k, wanted in rule.items():
            if k not in by_key:
                col.add(f"exclude[{i}].{k}", f"'{k}' is not an axis", choose_one_of(k, keys))
                continue
            for w in wanted if isinstance(wanted, list) else [wanted]:
                if by_key[k].index_of(w) is None:
                    col.add(f"exclude[{i}].{k}", f"{w!r} is not a value of axis '{k}'",
                            choose_one_of(str(w), by_key[k].labels))
    for k, wanted in model.reference.items():
        if k not in by_key:
            col.add(f"reference.{k}", f"'{k}' is not an axis", choose_one_of(k, keys))
        elif by_key[k].index_of(wanted) is None:
            col.add(f"reference.{k}", f"{wanted!r} is not a value of axis '{k}'",
                    choose_one_of(str(wanted), by_key[k].labels))
    for i, k in enumerate(model.compare or []):
        if k not in by_key:
            col.add(f"compare[{i}]", f"'{k}' is not an axis", choose_one_of(k, keys))
    if not fatal:  # counted before any cell is made
        sizes = [len(g[0].values) for g in factors(axes, model.zip)]
        cells = math.prod(sizes)
        if cells > MAX_CELLS:
            col.add("axes", f"the study has {cells:,} cells (the product of its axes: "
                    + " × ".join(str(n) for n in sizes) + f"); at most {MAX_CELLS:,}",
                    "split it into several studies, or zip or exclude axes")  # fmt: skip
            fatal = True
    return bad, (None if fatal else rules)


def cell_files(data: dict[str, Any]) -> list[str]:
    """The files a cell's config needs (mesh, keyframes), as written."""
    files = []
    mesh = data.get("mesh")
    if isinstance(mesh, dict) and isinstance(mesh.get("path"), str):
        files.append(mesh["path"])
    elif isinstance(mesh, str) and ("/" in mesh or Path(mesh).suffix):
        files.append(mesh)
    for k in data.get("keyframes") or []:
        if isinstance(k, dict):
            files += [k[a] for a in ("rawfield", "npz") if isinstance(k.get(a), str)]
    return files


def attribute(
    col: Collector,
    issue: ConfigIssue,
    applied: dict[str, tuple[str, str]],
    base_where: str,
    base_file: str | None,
    label: str,
) -> None:
    """Report a cell's config issue at the axis value that set its key, else at the base."""
    p = issue.path
    best = None
    for norm, (_key, where) in applied.items():
        if p == norm or p.startswith((norm + ".", norm + "[")):
            if best is None or len(norm) > len(best[0]):
                best = (norm, where)
    if best is not None:
        norm, where = best
        at = f" (at {p})" if p != norm else ""
        col.cell(where, issue.message + at, issue.suggestion, label)
        return
    path = f"{base_where}.{p}" if p else base_where
    msg = issue.message + (f" (base config {base_file})" if base_file else "")
    suggestion = issue.suggestion
    if issue.message == "required key is missing":
        suggestion = "set it in the base config or as an axis"
    col.cell(path, msg, suggestion, label)
