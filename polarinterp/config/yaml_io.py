"""The one strict YAML reader of run configs.

:func:`load_yaml_file` is the only way a config file becomes Python data; every problem is
a :class:`~polarinterp.config.errors.ConfigValidationError` with one issue naming the
file (and the line where there is one):

- the path must be a regular file within :data:`~polarinterp.io.files.MAX_CONFIG_BYTES`
  (FIFOs, devices, directories refused before opening; :mod:`polarinterp.io.files`);
- a NUL byte means a binary file (refused with its line); the text must be UTF-8 (a
  UTF-8 byte-order mark is allowed), a bad byte is reported with its line and column;
- the YAML is parsed with PyYAML's safe loader (no Python objects; its events from
  libyaml's C scanner and parser where PyYAML has them, the nodes built in Python) plus: **duplicate
  keys** in one mapping are refused with both lines (YAML says keys are unique; PyYAML
  silently keeps the last); nesting deeper than :data:`MAX_DEPTH` is refused (instead of
  a ``RecursionError``), and so is a document that expands to more than
  :data:`MAX_NODES` values through aliases (a "billion laughs" file would otherwise make
  validation run for hours);
- YAML merge keys (``<<: *base``) work as usual: keys written in the mapping override
  merged ones without counting as duplicates.
"""

from __future__ import annotations

import os
import re
from typing import Any

import yaml

from polarinterp.config.errors import ConfigIssue, ConfigValidationError
from polarinterp.errors import InputError

__all__ = ["MAX_DEPTH", "MAX_NODES", "dump_yaml", "load_yaml_file", "load_yaml_text"]

MAX_DEPTH = 64
"""Deepest accepted nesting of mappings / sequences."""

MAX_NODES = 1_000_000
"""Most values a document may expand to (aliases counted every time they are used)."""


class _RefusedError(Exception):
    """Raised inside the loader; carries the message (and line) to report."""


class _Strict:
    """What the strict loaders add (mixin): duplicate keys and over-deep nesting refused."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark  # type: ignore[attr-defined]
                raise _RefusedError(
                    f"nesting deeper than {MAX_DEPTH} levels (line {mark.line + 1})"
                )
            return yaml.composer.Composer.compose_node(self, parent, index)  # type: ignore[arg-type]
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    raise _RefusedError(
                        f"a mapping key must be a scalar (line {key_node.start_mark.line + 1})"
                    ) from None
                line = key_node.start_mark.line + 1
                if key in seen:
                    raise _RefusedError(
                        f"duplicate key {key!r} (line {line}; first given on line {seen[key]})"
                    )
                seen[key] = line
        return yaml.constructor.SafeConstructor.construct_mapping(self, node, deep=deep)  # type: ignore[arg-type]


if yaml.__with_libyaml__:
    from yaml._yaml import CParser

    class _StrictLoader(  # type: ignore[misc]
        _Strict, yaml.composer.Composer, CParser, yaml.constructor.SafeConstructor,
        yaml.resolver.Resolver,
    ):
        """PyYAML's safe loader, strict, its events from libyaml's scanner and parser (C)
        and its nodes composed, resolved and constructed in Python as the pure loader's
        (the depth check and the implicit resolvers run there): a 4 MB config parses
        about 3× faster (17 → 5.4 s), the scanning in Python having been most of it."""

        def __init__(self, stream: str) -> None:
            CParser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)

else:  # pragma: no cover - PyYAML without libyaml

    class _StrictLoader(_Strict, yaml.SafeLoader):  # type: ignore[no-redef]
        """PyYAML's safe loader, strict: pure Python."""


# YAML 1.1 (PyYAML) reads 1e-3, 1E5 and 1.0e3 as strings: its floats need a dot and a
# signed exponent. YAML 1.2's core schema reads them as the numbers a user means; ints
# and the 1.1 floats resolve as before (those resolvers come first).
_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$")


class _Dumper(yaml.SafeDumper):
    """Safe dumper that quotes the strings :func:`load_yaml_text` would read as numbers
    (``'1e3'``), so a dumped config reads back equal."""


# the loaders read them as floats, the dumper quotes them
for _cls in (_StrictLoader, _Dumper):
    _cls.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+.0123456789"))


def dump_yaml(data: Any) -> str:
    """``data`` as YAML text that :func:`load_yaml_text` reads back equal (key order kept)."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False)


def _count(data: Any, limit: int) -> None:
    """Raise :class:`_RefusedError` if ``data`` expands to more than ``limit`` values."""
    stack = [data]
    n = 0
    while stack:
        x = stack.pop()
        n += 1
        if n > limit:
            raise _RefusedError(
                f"the document holds more than {limit} values, counting those its YAML "
                "aliases repeat (a run or study config holds far fewer; put large data in "
                "a keyframe file)"
            )
        if isinstance(x, dict):
            stack.extend(x.keys())
            stack.extend(x.values())
        elif isinstance(x, list):
            stack.extend(x)


def _issue(label: str, message: str) -> ConfigValidationError:
    return ConfigValidationError([ConfigIssue(label, "", message)])


def load_yaml_text(text: str, label: str) -> Any:
    """Parse YAML text strictly (see the module docstring).

    Parameters
    ----------
    text : str
    label : str
        Names the source in messages.

    Raises
    ------
    ConfigValidationError
    """
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # safe: SafeConstructor's tags only
        _count(data, MAX_NODES)
    except _RefusedError as err:
        raise _issue(label, f"invalid YAML: {err}") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise _issue(label, f"invalid YAML: {problem}{where}") from None
    except RecursionError:
        raise _issue(label, "invalid YAML: nested too deeply") from None
    except ValueError as err:  # int() of more digits than Python converts; a bad date
        why = ("an integer of thousands of digits" if "digits" in str(err)
               else " ".join(str(err).split())[:100])  # fmt: skip
        raise _issue(label, f"invalid YAML: {why}") from None
    return data


def load_yaml_file(path: str | os.PathLike[str]) -> Any:
    """Read and parse a YAML config file strictly (see the module docstring).

    Returns
    -------
    object
        The parsed document (``None`` for an empty one).

    Raises
    ------
    ConfigValidationError
        One issue naming the file: not found, not a regular file, too large, binary,
        not UTF-8, invalid YAML, duplicate keys, too deep, too large an expansion.
    """
    from polarinterp.io.files import read_input_bytes

    label = str(path)
    try:
        raw = read_input_bytes(path, kind="config")
    except InputError as err:
        msg = str(err)
        if msg.endswith(": file not found"):
            raise _issue(label, "config file not found") from None
        prefix = f"{label}: "
        raise _issue(label, msg[len(prefix):] if msg.startswith(prefix) else msg) from None
    nul = raw.find(b"\0")
    if nul >= 0:
        line = raw[:nul].count(b"\n") + 1
        raise _issue(label, f"binary file, not YAML text (NUL byte on line {line})")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise _issue(
            label, f"not UTF-8 text: byte 0x{raw[exc.start]:02x} on line {line}, column {col}"
        ) from None
    return load_yaml_text(text, label)
