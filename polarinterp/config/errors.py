"""Config errors: collected, each with file, dotted key path, cause and suggestion.

Every problem found while loading or resolving a config becomes a
:class:`ConfigIssue`; they are reported together in one
:class:`ConfigValidationError` whose message has one issue per line::

    bad.yaml: stages.matcher.backend: unknown lp backend 'higs' — choose one of:
    cvxpy, highs-ipm, highs-lp, highs-milp (did you mean 'highs-lp'?)
"""

from __future__ import annotations

import re
import types
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError

from polarinterp.errors import ConfigError
from polarinterp.registry import choose_one_of

__all__ = [
    "ConfigIssue",
    "ConfigValidationError",
    "KeyedValueError",
    "dotted",
    "issues_from_validation_error",
]

Loc = Sequence[str | int]


class KeyedValueError(ValueError):
    """A model validator's error about one key below the model (e.g. ``keyframes[1].t``
    from :class:`~polarinterp.config.models.RunConfig`'s check of the times), so the
    message names that key rather than the model's.

    Parameters
    ----------
    loc : sequence of str or int
        Key path below the model being validated.
    message : str
    """

    def __init__(self, loc: Loc, message: str) -> None:
        # the text names the key too: pydantic's own message (``RunConfig.model_validate``
        # in Python) puts the error at the model, not at the key
        super().__init__(f"{dotted(loc)}: {message}")
        self.loc = tuple(loc)
        self.message = message


def dotted(loc: Loc) -> str:
    """``("keyframes", 1, "design")`` → ``"keyframes[1].design"``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


@dataclass(frozen=True)
class ConfigIssue:
    """One problem in a config.

    Attributes
    ----------
    file : str or None
        The config file (as given by the user).
    path : str
        Dotted key path (``""`` for the whole file).
    message : str
        The cause.
    suggestion : str or None
        What to do (e.g. ``"choose one of: … (did you mean …?)"``).
    """

    file: str | None
    path: str
    message: str
    suggestion: str | None = None

    def __str__(self) -> str:
        head = self.file or "<config>"
        where = f"{head}: {self.path}: " if self.path else f"{head}: "
        tail = f" — {self.suggestion}" if self.suggestion else ""
        return f"{where}{self.message}{tail}"


class ConfigValidationError(ConfigError):
    """Every issue of one or more configs; ``str()`` is one issue per line.

    Attributes
    ----------
    issues : tuple of ConfigIssue
    """

    def __init__(self, issues: Iterable[ConfigIssue]) -> None:
        self.issues: tuple[ConfigIssue, ...] = tuple(issues)
        super().__init__("\n".join(str(i) for i in self.issues))


# -- walking a model along a pydantic error location -------------------------------------
def _unwrap(tp: Any) -> Any:
    while get_origin(tp) is typing.Annotated:
        tp = get_args(tp)[0]
    return tp


def _union_members(tp: Any) -> tuple[Any, ...]:
    origin = get_origin(tp)
    if origin is Union or origin is types.UnionType:
        return tuple(_unwrap(a) for a in get_args(tp) if a is not type(None))
    return ()


def _tag_of(model: Any) -> set[str]:
    """Literal values of a model's discriminator-like ``Literal`` fields."""
    tags: set[str] = set()
    if isinstance(model, type) and issubclass(model, BaseModel):
        for f in model.model_fields.values():
            ann = _unwrap(f.annotation)
            if get_origin(ann) is typing.Literal:
                tags.update(str(a) for a in get_args(ann))
    return tags


def _smart_tag_member(members: tuple[Any, ...], part: str | int) -> Any | None:
    """The union member a loc part names, when it is pydantic's tag of a smart-union member
    (``"int"``, ``"list[int]"``, ``"literal['auto']"``, ``"constrained-int"``,
    ``"function-after[_check(), AxisValues]"``, a model's class name); ``None`` if ``part``
    is a key (an int, or a field of a model member)."""
    if not isinstance(part, str):
        return None
    if any(isinstance(m, type) and issubclass(m, BaseModel) and part in m.model_fields
           for m in members):  # fmt: skip
        return None
    for m in members:
        if isinstance(m, type) and re.fullmatch(rf"(?:.*\W)?{re.escape(m.__name__)}\W*", part):
            return m
    head = re.match(r"(?:constrained-|lax-or-strict\[|json-or-python\[)?([a-z_]+)", part)
    for m in members:
        origin = get_origin(_unwrap(m)) or _unwrap(m)
        name = "literal" if origin is typing.Literal else getattr(origin, "__name__", "")
        if head and name.lower() == head.group(1):
            return m
    return members[0]  # a tag of a kind not recognised: still not a key


#: pydantic error types that only say the input is not of the member's kind: beside a
#: real error of another member at the same key they are noise; alone, one line per key
_MISSES = re.compile(r".*_type$|.*_parsing$|literal_error$|is_instance_of$|enum$")


def _expectation(message: str) -> str:
    """``"'auto'"`` of ``"input should be 'auto' (got 'maybe')"``."""
    text = re.sub(r"^[Ii]nput should be ", "", message)
    text = re.sub(r" \(got .*\)$", "", text)
    return text.split(", unable to")[0]


def _drop_union_type_misses(issues: list[tuple[str, str, ConfigIssue]]) -> list[ConfigIssue]:
    """Of a union's errors at one key, those of the member the input meant: a "should be a
    valid list" beside the model member's own error is dropped; when every member only
    missed (a wrong kind of value), one line lists what the key takes."""
    real = {path for path, etype, _ in issues if not _MISSES.fullmatch(etype)}
    paths = {path for path, _, _ in issues}
    out: list[ConfigIssue | str] = []  # a str: where the misses of that key go (in order)
    misses: dict[str, list[ConfigIssue]] = {}
    for path, etype, issue in issues:
        if not _MISSES.fullmatch(etype):
            out.append(issue)
        elif path not in real and not any(p.startswith((path + ".", path + "[")) for p in paths):
            if path not in misses:  # no member got further at this key
                out.append(path)
            misses.setdefault(path, []).append(issue)
    return [_merged(misses[x]) if isinstance(x, str) else x for x in out]


def _merged(group: list[ConfigIssue]) -> ConfigIssue:
    """One line for a key every union member missed: what each would have taken."""
    if len(group) == 1:
        return group[0]
    got = re.search(r" \(got (.*)\)$", group[0].message)
    wanted = list(dict.fromkeys(_expectation(i.message) for i in group))
    msg = "input should be " + " or ".join(wanted) + (f" (got {got.group(1)})" if got else "")
    return ConfigIssue(group[0].file, group[0].path, msg, group[0].suggestion)


def _walk(root: Any, loc: Loc) -> tuple[list[str | int], Any]:
    """Clean ``loc`` (drop union tags) and return the type of its parent."""
    clean: list[str | int] = []
    tp: Any = root
    parent: Any = root
    for part in loc:
        tp = _unwrap(tp)
        members = _union_members(tp)
        while len(members) == 1:  # Optional[X], or Optional[Annotated[Union]]
            tp = members[0]
            members = _union_members(tp)
        if members:
            chosen = next((m for m in members if str(part) in _tag_of(m)), None)
            if chosen is not None:  # a discriminated-union tag: not a key
                tp = chosen
                continue
            smart = _smart_tag_member(members, part)
            if smart is not None:  # pydantic's tag of a union member (list[int], …): not a key
                tp = smart
                continue
            tp = next((m for m in members if isinstance(m, type)
                       and issubclass(m, BaseModel)), members[0])
        parent = tp
        clean.append(part)
        if isinstance(tp, type) and issubclass(tp, BaseModel) and isinstance(part, str):
            field = tp.model_fields.get(part)
            tp = field.annotation if field is not None else Any
        elif get_origin(tp) in (list, tuple, typing.Sequence) and isinstance(part, int):
            args = get_args(tp)
            tp = args[0] if args else Any
        elif get_origin(tp) is dict:
            args = get_args(tp)
            tp = args[1] if len(args) == 2 else Any
        else:
            tp = Any
    return clean, _unwrap(parent)


def _fields_of(tp: Any) -> list[str]:
    members = _union_members(tp) or (tp,)
    names: list[str] = []
    for m in members:
        if isinstance(m, type) and issubclass(m, BaseModel):
            names.extend(f.alias or n for n, f in m.model_fields.items())
    return names


def _short(value: Any, limit: int = 60) -> str:
    from polarinterp.limits import shown

    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 100:
        return shown(value)  # repr() refuses integers of more than 4300 digits
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def issues_from_validation_error(
    err: ValidationError,
    *,
    file: str | None,
    model: type[BaseModel],
    prefix: Loc = (),
    unknown_key_label: str | None = None,
) -> list[ConfigIssue]:
    """Translate a pydantic :class:`ValidationError` into :class:`ConfigIssue` s.

    Parameters
    ----------
    err : pydantic.ValidationError
    file : str or None
        For the messages.
    model : type of BaseModel
        The model that was validated (to list valid keys for suggestions).
    prefix : sequence
        Key path of ``model`` inside the config (e.g. ``("stages", "matcher", "options")``).
    unknown_key_label : str, optional
        Word for an unknown key at the top of ``model`` (default ``"key"``;
        ``"option"`` for options models).

    Returns
    -------
    list of ConfigIssue
    """
    issues: list[ConfigIssue] = []
    tagged: list[tuple[str, str, ConfigIssue]] = []  # (path, error type, issue)
    for e in err.errors(include_url=False):
        n_before = len(issues)
        loc, parent = _walk(model, e["loc"])
        path = dotted([*prefix, *loc])
        cause = (e.get("ctx") or {}).get("error")
        if isinstance(cause, KeyedValueError):  # a model validator naming a key below it
            path = dotted([*prefix, *loc, *cause.loc])
        etype = e["type"]
        if etype == "extra_forbidden":
            key = str(loc[-1]) if loc else "?"
            container = dotted([*prefix, *loc[:-1]])
            label = unknown_key_label if len(loc) == 1 and unknown_key_label else "key"
            if container == "stages":
                label = "stage"
            elif container == "backends":
                label = "backend kind"
            issues.append(ConfigIssue(
                file, path, f"unknown {label} '{key}'", choose_one_of(key, _fields_of(parent))
            ))
        elif etype == "missing":
            issues.append(ConfigIssue(file, path, "required key is missing"))
        elif isinstance(cause, KeyedValueError):  # the path names the key already
            issues.append(ConfigIssue(file, path, cause.message))
        else:
            msg = str(e["msg"])
            for head in ("Value error, ", "Assertion failed, "):
                if msg.startswith(head):
                    msg = msg[len(head):]
            if etype not in ("value_error", "assertion_error") and "input" in e:
                msg = f"{msg[:1].lower()}{msg[1:]} (got {_short(e['input'])})"
            issues.append(ConfigIssue(file, path, msg))
        tagged.extend((path, etype, issue) for issue in issues[n_before:])
    return _drop_union_type_misses(tagged)
