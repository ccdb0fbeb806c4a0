"""Dotted config keys: parse them, check them against the run-config schema, set them.

A study's axes name run-config keys the way error messages print them
(:func:`polarinterp.config.errors.dotted`): ``stages.matcher``,
``stages.detail_interpolator.options.tol``, ``backends.poisson``, ``mesh``, ``N``,
``keyframes[1].design``. :func:`check_key` walks :class:`~polarinterp.config.RunConfig`
along such a key (anything below an ``options`` mapping is the chosen implementation's
and is checked when the cell is resolved); :func:`set_key` writes a value into a
config mapping, expanding the shorthands on the way (``matcher: lp`` is
``matcher: {name: lp}``, ``mesh: icosphere:2`` is ``mesh: {name: icosphere:2}``).
:func:`absolute_paths` makes a mapping's file paths (mesh, keyframe files) absolute, so
that a base config's and a study's relative paths each keep their own directory; in
those paths ``${NAME}`` and ``${NAME:-default}`` are replaced by environment variables
(:func:`expand_vars`: ``${POLARINTERP_SHARED:-../../shared}/meshes/lion.off``).
"""

from __future__ import annotations

import copy
import re
import types
import typing
from pathlib import Path
from typing import Any, get_args, get_origin

from pydantic import BaseModel

from polarinterp.config.envvars import expand_vars
from polarinterp.config.errors import dotted
from polarinterp.config.models import RunConfig
from polarinterp.registry import choose_one_of

__all__ = [
    "KeyPathError",
    "absolute_paths",
    "check_key",
    "expand_vars",
    "parse_key",
    "set_key",
]

_PART = re.compile(r"([^.\[\]]+)|\[([0-9]+)\]")


class KeyPathError(ValueError):
    """A key that does not fit the schema or the mapping; ``suggestion`` says what does."""

    def __init__(self, message: str, suggestion: str | None = None) -> None:
        super().__init__(message)
        self.suggestion = suggestion


def parse_key(key: str) -> tuple[str | int, ...]:
    """``"keyframes[1].design"`` → ``("keyframes", 1, "design")`` (``.1`` works too).

    Raises
    ------
    KeyPathError
        An empty key or one with stray characters.
    """
    parts: list[str | int] = []
    pos = 0
    text = str(key)
    while pos < len(text):
        if text[pos] == "." and parts:
            pos += 1
        m = _PART.match(text, pos)
        if m is None:
            raise KeyPathError(f"cannot parse key {key!r}", "write keys like stages.matcher")
        name, index = m.groups()
        digits = index if index is not None else (name if name.isdigit() else None)
        if digits is not None and len(digits) > 9:  # no list in a config is that long
            from polarinterp.limits import shown

            raise KeyPathError(f"key {shown(key)}: list index {shown(digits)} is out of range",
                               "write keys like keyframes[1].design")  # fmt: skip
        parts.append(int(digits) if digits is not None else name)
        pos = m.end()
    if not parts or isinstance(parts[0], int):
        raise KeyPathError(f"cannot parse key {key!r}", "write keys like stages.matcher")
    return tuple(parts)


def _unwrap(tp: Any) -> Any:
    while get_origin(tp) is typing.Annotated:
        tp = get_args(tp)[0]
    args = [a for a in get_args(tp) if a is not type(None)]
    if get_origin(tp) in (typing.Union, types.UnionType):
        models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        if len(models) == 1:
            return models[0]
        if len(args) == 1:
            return _unwrap(args[0])
        return Any  # a discriminated union (keyframe designs): checked per cell
    return tp


def check_key(key: str) -> tuple[str | int, ...]:
    """Check that ``key`` names a run-config key; return its parts.

    Raises
    ------
    KeyPathError
        An unknown key at some level, with the valid ones as suggestion.
    """
    parts = parse_key(key)
    tp: Any = RunConfig
    for i, part in enumerate(parts):
        tp = _unwrap(tp)
        if tp is Any or get_origin(tp) is dict or tp is dict:
            return parts  # options mappings and design specs: validated per cell
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if isinstance(part, int) or part not in tp.model_fields:
                where = dotted(parts[:i]) or "the run config"
                raise KeyPathError(
                    f"unknown key '{part}' in {where}",
                    choose_one_of(str(part), list(tp.model_fields)),
                )
            tp = tp.model_fields[part].annotation
        elif get_origin(tp) in (list, tuple):
            if not isinstance(part, int):
                raise KeyPathError(
                    f"{dotted(parts[:i])} is a list: index it ({dotted(parts[:i])}[0])"
                )
            args = get_args(tp)
            tp = args[0] if args else Any
        else:
            raise KeyPathError(f"{dotted(parts[:i])} is a value, it has no key '{part}'")
    return parts


def _mesh_shorthand(value: str) -> dict[str, Any]:
    if "/" in value or "\\" in value or Path(value).suffix:
        return {"path": value}
    return {"name": value}


def _expand(container_key: tuple[str | int, ...], value: Any) -> Any:
    """A string shorthand as the mapping it stands for (``None`` if it is not one)."""
    if not isinstance(value, str):
        return None
    if container_key == ("mesh",):
        return _mesh_shorthand(value)
    if len(container_key) == 2 and container_key[0] in ("stages", "backends"):
        return {"name": value}
    return None


def set_key(data: dict[str, Any], parts: tuple[str | int, ...], value: Any) -> None:
    """Set ``parts`` to (a deep copy of) ``value`` in ``data``, creating mappings on the way.

    Raises
    ------
    KeyPathError
        A list index beyond the base's list, or a key below a plain value.
    """
    cur: Any = data
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(part, int):
            if not isinstance(cur, list) or not -len(cur) <= part < len(cur):
                n = len(cur) if isinstance(cur, list) else 0
                raise KeyPathError(
                    f"{dotted(parts[: i + 1])}: the base has {n} entries there",
                    "give the whole list as the axis value instead",
                )
            child = cur[part]
        else:
            child = cur.get(part)
        if child is None:
            child = [] if isinstance(nxt, int) else {}
        expanded = _expand(parts[: i + 1], child)
        if expanded is not None:
            child = expanded
        if not isinstance(child, (dict, list)):
            raise KeyPathError(
                f"{dotted(parts[: i + 1])} is {child!r} in the base, it has no key '{nxt}'",
                f"set {dotted(parts[: i + 1])} itself",
            )
        cur[part] = child
        cur = child
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(cur, list) or not -len(cur) <= last < len(cur):
            raise KeyPathError(
                f"{dotted(parts)}: the base has no entry {last} there",
                "give the whole list as the axis value instead",
            )
    elif not isinstance(cur, dict):
        raise KeyPathError(f"{dotted(parts[:-1])} is not a mapping")
    cur[last] = copy.deepcopy(value)


def _absolute(value: Any, base_dir: Path) -> Any:
    if not isinstance(value, str) or not value:
        return value
    p = Path(expand_vars(value)).expanduser()
    return str(p if p.is_absolute() else (base_dir / p).resolve())


def absolute_paths(data: Any, base_dir: Path) -> Any:
    """A copy of a config mapping with its mesh and keyframe file paths absolute.

    Relative paths are taken relative to ``base_dir``; absolute ones are kept, so a
    mapping can be made absolute once per origin (the base config's directory, then
    the study's).
    """
    if not isinstance(data, dict):
        return data
    out = copy.deepcopy(data)
    mesh = out.get("mesh")
    if isinstance(mesh, str) and "path" in _mesh_shorthand(mesh):
        out["mesh"] = _absolute(mesh, base_dir)
    elif isinstance(mesh, dict) and isinstance(mesh.get("path"), str):
        mesh["path"] = _absolute(mesh["path"], base_dir)
    keys = out.get("keyframes")
    if isinstance(keys, list):
        for k in keys:
            if isinstance(k, dict):
                for attr in ("rawfield", "npz"):
                    if isinstance(k.get(attr), str):
                        k[attr] = _absolute(k[attr], base_dir)
    return out
