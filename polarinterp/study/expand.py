"""Cells of a study: the product of its axes, ``zip`` groups varying together, minus ``exclude``.

:func:`axis_table` lists every axis with its values and labels (``seeds`` becomes the
axis ``seed``); :func:`factors` groups them into the factors of the product (a ``zip``
group is one factor); :func:`expand` yields each cell as ``{axis: value index}`` in
product order (first factor slowest) with the excluded cells left out.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from polarinterp.study.model import StudyModel

__all__ = ["Axis", "axis_table", "expand", "factors", "label_of", "matches"]


@dataclass(frozen=True)
class Axis:
    """One axis: its dotted key, values and their labels (distinct strings)."""

    key: str
    values: tuple[Any, ...]
    labels: tuple[str, ...]
    typed: bool = False

    def column(self, i: int) -> Any:
        """The results-table value of value ``i``: the value itself for an unlabelled axis
        of numbers of one type (``N``, ``frames``, ``seed``), else its label."""
        return self.values[i] if self.typed else self.labels[i]

    def index_of(self, wanted: Any) -> int | None:
        """The index of a value given by label or by value (``None`` if absent)."""
        for i, (v, lab) in enumerate(zip(self.values, self.labels, strict=True)):
            if (isinstance(wanted, str) and wanted == lab) or _same(wanted, v):
                return i
        return None


def _same(a: Any, b: Any) -> bool:
    if type(a) is bool or type(b) is bool:  # True == 1 in Python, not in a study
        return type(a) is type(b) and a == b
    return a == b


def label_of(key: str, value: Any) -> str:
    """A short label for an axis value (scalars as themselves; mappings abbreviated)."""
    if value is None:
        return "default"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (int, float, str)):
        text = str(value)
        if key in ("mesh", "base") and ("/" in text or "\\" in text or Path(text).suffix):
            return Path(text).stem
        return text
    if isinstance(value, dict):
        for name_key in ("name", "path"):
            if isinstance(value.get(name_key), str) and len(value) <= 2:
                head = value[name_key]
                head = Path(head).stem if name_key == "path" else head
                rest = {k: v for k, v in value.items() if k != name_key}
                return head if not rest else f"{head} {_compact(rest)}"
    return _compact(value)


def _compact(value: Any, limit: int = 48) -> str:
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    if len(text) <= limit:
        return text
    digest = hashlib.sha256(text.encode()).hexdigest()[:6]
    return f"{text[: limit - 8]}…{digest}"


def axis_table(model: StudyModel) -> list[Axis]:
    """Every axis of ``model`` in file order, ``seed`` (from ``seeds``) last."""
    out = []
    for key in model.axes:
        values, labels = model.axis_values(key)
        kinds = {type(v) for v in values}
        typed = labels is None and len(kinds) == 1 and kinds <= {int, float, bool}
        if labels is None:
            labels = [label_of(key, v) for v in values]
            seen: dict[str, int] = {}
            for i, lab in enumerate(labels):  # make automatic labels distinct
                if lab in seen:
                    labels[i] = f"{lab} #{i}"
                seen.setdefault(lab, i)
        out.append(Axis(key, tuple(values), tuple(labels), typed=typed))
    if model.seeds is not None:
        seeds = list(range(model.seeds)) if isinstance(model.seeds, int) else list(model.seeds)
        out.append(Axis("seed", tuple(seeds), tuple(str(s) for s in seeds), typed=True))
    return out


def factors(axes: list[Axis], zips: list[list[str]]) -> list[list[Axis]]:
    """The factors of the product: each ``zip`` group (in the position of its first axis)
    and every other axis alone."""
    by_key = {a.key: a for a in axes}
    group_of: dict[str, int] = {}
    for g, keys in enumerate(zips):
        for k in keys:
            group_of.setdefault(k, g)
    out: list[list[Axis]] = []
    placed: set[int] = set()
    for a in axes:
        g = group_of.get(a.key)
        if g is None:
            out.append([a])
        elif g not in placed:
            placed.add(g)
            out.append([by_key[k] for k in zips[g] if k in by_key])
    return out


def matches(cell: dict[str, int], axes: dict[str, Axis], rule: dict[str, Any]) -> bool:
    """Whether ``cell`` has, on every axis of ``rule``, one of the rule's values."""
    for key, wanted in rule.items():
        axis = axes[key]
        options = wanted if isinstance(wanted, list) else [wanted]
        idx = {axis.index_of(w) for w in options}
        if cell[key] not in idx:
            return False
    return True


def expand(
    axes: list[Axis], zips: list[list[str]], exclude: list[dict[str, Any]]
) -> Iterator[dict[str, int]]:
    """Every cell as ``{axis key: value index}``, product order, excluded cells left out.

    ``zips`` and ``exclude`` must already be checked (known axes, equal lengths).
    """
    by_key = {a.key: a for a in axes}
    groups = factors(axes, zips)
    ranges = [range(len(g[0].values)) for g in groups]
    for combo in itertools.product(*ranges):
        cell = {a.key: i for g, i in zip(groups, combo, strict=True) for a in g}
        if not any(matches(cell, by_key, rule) for rule in exclude):
            yield cell
