"""Environment variables in file paths: ``${NAME}`` and ``${NAME:-default}``.

Run configs and study files may name files through an environment variable, so one file
serves several machines: ``mesh: ${POLARINTERP_SHARED:-../../shared}/meshes/bumpy.off``
reads the mesh from ``$POLARINTERP_SHARED/meshes`` when the variable is set (and not
empty), else from ``../../shared/meshes`` relative to the file. Only path values are
expanded (a mesh file, keyframe field files, a study's ``base``; ``mesh: ${MESH}`` may
also hold a built-in mesh's name), never other names or options.
"""

from __future__ import annotations

import os
import re

__all__ = ["expand_vars", "unset_note"]

_VAR = re.compile(r"\$\{(\w+)(?::-([^}]*))?\}")


def expand_vars(text: str) -> str:
    """``${NAME}`` → the environment variable (left as is when unset), ``${NAME:-default}``
    → the variable when set and not empty, else ``default``."""

    defaulted: list[str] = []

    def sub(m: re.Match[str]) -> str:
        value = os.environ.get(m.group(1))
        if value:
            return value
        if m.group(2) is not None:
            defaulted.append(m.group(1))
            return m.group(2)
        return m.group(0)

    out = _VAR.sub(sub, text)
    if defaulted:  # for unset_note: a missing file then says the default was used
        if len(_DEFAULTED) > 256:
            _DEFAULTED.clear()
        _DEFAULTED[out] = defaulted
    return out


#: Texts :func:`expand_vars` produced with a ``${NAME:-default}`` default, and the names.
_DEFAULTED: dict[str, list[str]] = {}


def unset_note(text: str) -> str:
    """``" (environment variable DATA is not set)"`` when ``text`` still holds a
    ``${DATA}`` whose variable is unset or empty (:func:`expand_vars` leaves it as is), or
    when it is (the end of) a text expanded with ``${DATA:-default}``'s default, for a
    "file not found" message; ``""`` otherwise."""
    names = [m.group(1) for m in _VAR.finditer(text) if m.group(2) is None
             and not os.environ.get(m.group(1))]  # fmt: skip
    if not names:
        # a path made absolute ends with the text expand_vars produced from a default
        used = [n for out, ns in _DEFAULTED.items() if text.endswith(out) for n in ns
                if not os.environ.get(n)]  # fmt: skip
        if used:
            listed = ", ".join(dict.fromkeys(used))
            return f" (environment variable {listed} is not set: its default was used)"
        return ""
    listed = ", ".join(dict.fromkeys(names))
    return f" (environment variable {listed} {'is' if len(names) == 1 else 'are'} not set)"

