"""Load a study file: validate it, expand its cells and resolve every one before anything runs.

:func:`load_study` (a file) and :func:`parse_study` (a mapping) return a :class:`Study`
whose cells each hold their run config, its :class:`~polarinterp.config.ResolvedConfig`
and fingerprint. Every problem — the study's structure, an axis key the run-config
schema does not have, a ``zip`` / ``exclude`` / ``reference`` naming an unknown axis
or value, a cell whose config does not resolve (a wrong value type, an unknown name, a
backend lacking a capability the stage needs, a missing optional package or file), two
cells that are the same run — is collected into one
:class:`~polarinterp.config.ConfigValidationError`; an issue caused by an axis value
names ``axes.KEY[i]`` and the cell's values. :func:`is_study_file` tells a study from a
run config by its top-level keys.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from polarinterp.config.errors import (
    ConfigIssue,
    ConfigValidationError,
    dotted,
    issues_from_validation_error,
)
from polarinterp.config.load import parse_config
from polarinterp.config.models import RunConfig
from polarinterp.config.resolve import resolve
from polarinterp.config.resolved import ResolvedConfig
from polarinterp.config.yaml_io import dump_yaml
from polarinterp.registry import PolarInterpPluginManager, get_plugin_manager
from polarinterp.study.checks import (
    Collector,
    attribute,
    cell_files,
    check_structure,
    load_bases,
    read_yaml,
)
from polarinterp.study.expand import Axis, axis_table, expand
from polarinterp.study.keys import KeyPathError, absolute_paths, parse_key, set_key
from polarinterp.study.model import StudyModel

__all__ = ["Cell", "Study", "is_study_file", "load_study", "parse_study"]

#: Axes compared as choices by default (the others are the cases they are compared on).
CHOICE_PREFIXES = ("stages.", "backends.")
CHOICE_KEYS = ("base", "pipeline")


@dataclass
class Cell:
    """One cell of a study: a run config, resolved.

    Attributes
    ----------
    index : int
        Position in the study's expansion order.
    values : dict
        Axis key → this cell's value as the results table shows it (its label, or the
        scalar itself for unlabelled scalar axes: :meth:`Axis.column`).
    raw : dict of str to Any
        Axis key → the value itself.
    config : dict
        The run config (a mapping with absolute paths; ``polarinterp run`` takes it as
        YAML: :meth:`yaml`).
    resolved : ResolvedConfig
    fingerprint : str
        ``resolved.fingerprint()``: the cell's key in the results.
    group : str
        The mesh and Poisson backend (cells of one group share a worker's prepared mesh).
    """

    index: int
    values: dict[str, str]
    raw: dict[str, Any]
    config: dict[str, Any]
    resolved: ResolvedConfig
    fingerprint: str
    group: str

    def label(self) -> str:
        """``key=value, …`` of the axes."""
        return ", ".join(f"{k}={v}" for k, v in self.values.items()) or "(the base config)"

    def run_config(self) -> RunConfig:
        """The cell's :class:`RunConfig`."""
        return parse_config(self.config, source=f"cell {self.index}")

    def yaml(self) -> str:
        """The cell's run config as YAML (what ``polarinterp run`` reads)."""
        return dump_yaml(self.config)


@dataclass
class Study:
    """A validated study with every cell resolved.

    Attributes
    ----------
    model : StudyModel
    source : str or None
        The study file (as given).
    directory : Path
        Relative paths of the study are relative to it.
    name : str
    axes : list of Axis
    cells : list of Cell
    skipped : list of (dict, str)
        Cells left out by ``missing_files: skip``: their values and the missing file.
    reference : dict of str to str
        Axis → label of its reference value.
    compare : list of str
        Axes compared as choices in the summary.
    text : str or None
        The study file's text (copied into the results directory).
    """

    model: StudyModel
    source: str | None
    directory: Path
    name: str
    axes: list[Axis]
    cells: list[Cell]
    skipped: list[tuple[dict[str, str], str]] = field(default_factory=list)
    reference: dict[str, str] = field(default_factory=dict)
    compare: list[str] = field(default_factory=list)
    text: str | None = None

    def axis(self, key: str) -> Axis:
        """The axis ``key``."""
        return next(a for a in self.axes if a.key == key)


def is_study_file(data_or_path: Any) -> bool:
    """Whether a parsed mapping (or a YAML file) is a study: it has ``axes`` or ``base`` at
    the top (no run config has either; other keys are then checked as study keys)."""
    data = data_or_path
    if isinstance(data_or_path, (str, Path)):
        from polarinterp.config.yaml_io import load_yaml_file

        try:  # the strict reader: never blocks on a FIFO, never reads /dev/zero
            data = load_yaml_file(data_or_path)
        except ConfigValidationError:
            return False  # the run-config path reports the problem
    return isinstance(data, Mapping) and bool({"axes", "base"} & set(data))


def load_study(
    path: str | Path, pm: PolarInterpPluginManager | None = None
) -> Study:
    """Read, validate, expand and resolve a study file.

    Parameters
    ----------
    path : str or Path
    pm : PolarInterpPluginManager, optional

    Returns
    -------
    Study

    Raises
    ------
    ConfigValidationError
        Every problem of the study and of its cells, with key paths.
    """
    path = Path(path)
    issues: list[ConfigIssue] = []
    data = read_yaml(path, str(path), "", issues)
    if issues:
        raise ConfigValidationError(issues)
    study = parse_study(data, source=str(path), base_dir=path.resolve().parent, pm=pm)
    from polarinterp.io.files import read_input_bytes

    study.text = read_input_bytes(path, kind="config").decode("utf-8-sig")  # checked above
    return study


def _group(resolved: ResolvedConfig) -> str:
    poisson = resolved.backends.get("poisson")
    key = {
        "mesh": resolved.mesh.model_dump(mode="json", exclude={"provider"}),
        "poisson": None if poisson is None else [poisson.name, poisson.options],
    }
    return json.dumps(key, sort_keys=True)


def parse_study(
    data: Any,
    *,
    source: str | None = None,
    base_dir: str | Path | None = None,
    pm: PolarInterpPluginManager | None = None,
) -> Study:
    """Validate an already-parsed study mapping (or a :class:`StudyModel`) and resolve its cells.

    Parameters
    ----------
    data : mapping or StudyModel
    source : str, optional
        The study file, for messages.
    base_dir : path, optional
        Relative paths are relative to it (default: the working directory).
    pm : PolarInterpPluginManager, optional

    Returns
    -------
    Study

    Raises
    ------
    ConfigValidationError
    """
    pm = pm or get_plugin_manager()
    directory = Path(base_dir) if base_dir is not None else Path.cwd()
    col = Collector(source)
    if isinstance(data, StudyModel):
        model = data
    else:
        if not isinstance(data, Mapping):
            what = "empty" if data is None else f"a {type(data).__name__}"
            raise ConfigValidationError([ConfigIssue(source, "", f"a study must be a "
                                                     f"mapping, this one is {what}")])
        try:
            model = StudyModel.model_validate(dict(data))
        except ValidationError as err:
            raise ConfigValidationError(
                issues_from_validation_error(err, file=source, model=StudyModel)
            ) from None
    axes = axis_table(model)
    bases, base_file = load_bases(model, col, directory)
    bad, rules = check_structure(model, axes, col)
    if rules is None or any(i.path == "base" for i in col.items):
        raise ConfigValidationError(col.issues())  # no well-defined cells to resolve
    by_key = {a.key: a for a in axes}
    cells: list[Cell] = []
    skipped: list[tuple[dict[str, str], str]] = []
    first_of: dict[str, int] = {}
    for combo in expand(axes, model.zip, rules):
        values = {k: by_key[k].column(i) for k, i in combo.items()}
        label = ", ".join(f"{k}={v}" for k, v in values.items()) or "(the base config)"
        base = bases[combo.get("base", 0)]
        if base is None:
            continue
        cfg = copy.deepcopy(base)
        applied: dict[str, tuple[str, str]] = {}  # normalised config key → (axis, where)
        ok = True
        # parents before children (shorter keys first, axis order otherwise): a child
        # axis (stages.matcher.options.loops) then edits its parent axis's value
        # (stages.matcher), whichever comes first in the file; applied after it, the
        # parent's value replaced the child's silently
        for key, i in sorted(combo.items(), key=lambda kv: len(parse_key(kv[0]))
                             if kv[0] != "base" else 0):  # fmt: skip
            if key == "base" or key in bad:
                continue
            where = f"axes.{key}[{i}]"
            parts = parse_key(key)
            try:
                set_key(cfg, parts, by_key[key].values[i])
            except KeyPathError as err:
                col.cell(where, str(err), err.suggestion, label)
                ok = False
                continue
            applied[dotted(parts)] = (key, where)
        if not ok:
            continue
        cfg = absolute_paths(cfg, directory)
        if model.missing_files == "skip":
            missing = [f for f in cell_files(cfg) if not Path(f).is_file()]
            if missing:
                skipped.append((values, f"{missing[0]} is absent"))
                continue
        base_where = f"axes.base[{combo['base']}]" if "base" in combo else "base"
        try:
            resolved = resolve(parse_config(cfg, source=source), pm)
        except ConfigValidationError as err:
            for issue in err.issues:
                attribute(col, issue, applied, base_where, base_file, label)
            continue
        fp = resolved.fingerprint()
        if fp in first_of:
            if not bad:  # with a bad axis left out, many cells coincide: noise after it
                other = cells[first_of[fp]]
                col.add("axes", f"cell {other.index} ({other.label()}) and the cell {label} "
                        "resolve to the same run", "drop one of the values (or exclude the cell)")
            continue
        first_of[fp] = len(cells)
        cells.append(Cell(
            index=len(cells), values=values,
            raw={k: by_key[k].values[i] for k, i in combo.items()},
            config=cfg, resolved=resolved, fingerprint=fp, group=_group(resolved),
        ))
    issues = col.issues()
    if not issues and not cells and not skipped:
        issues.append(ConfigIssue(source, "exclude", "every cell is excluded"))
    if issues:
        raise ConfigValidationError(issues)
    reference = {a.key: a.labels[0] for a in axes}
    for k, wanted in model.reference.items():
        reference[k] = by_key[k].labels[by_key[k].index_of(wanted)]  # type: ignore[index]
    compare = list(model.compare) if model.compare is not None else [
        a.key for a in axes
        if a.key in CHOICE_KEYS or a.key.startswith(CHOICE_PREFIXES)
    ]
    name = model.name or (Path(source).stem if source else "study")
    return Study(model=model, source=source, directory=directory, name=name, axes=axes,
                 cells=cells, skipped=skipped, reference=reference, compare=compare)


