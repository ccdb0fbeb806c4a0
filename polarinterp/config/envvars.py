"""Environment variables in file paths: ``${NAME}`` and ``${NAME:-default}``.

Run configs and study files may name files through an environment variable, so one file
serves several machines: ``mesh: ${POLARINTERP_SHARED:-../../shared}/meshes/bumpy.off``
reads the mesh from ``$POLARINTERP_SHARED/meshes`` when the variable is set (and not
empty), else from ``../../shared/meshes`` relative to the file. Only path values are
expanded (a mesh file, keyframe field files, a study's ``base``), never names or options.
"""

from __future__ import annotations

import os
import re

__all__ = ["expand_vars", "unset_note"]

_VAR = re.compile(r"\$\{(\w+)(?::-([^}]*))?\}")


def expand_vars(text: str) -> str:
    """``${NAME}`` → the environment variable (left as is when unset), ``${NAME:-default}``
    → the variable when set and not empty, else ``default``."""

    def sub(m: re.Match[str]) -> str:
        value = os.environ.get(m.group(1))
        if value:
            return value
        return m.group(2) if m.group(2) is not None else m.group(0)

    return _VAR.sub(sub, text)


def unset_note(text: str) -> str:
    """``" (environment variable DATA is not set)"`` when ``text`` still holds a
    ``${DATA}`` whose variable is unset or empty (:func:`expand_vars` leaves it as is), for
    a "file not found" message; ``""`` otherwise."""
    names = [m.group(1) for m in _VAR.finditer(text) if m.group(2) is None
             and not os.environ.get(m.group(1))]  # fmt: skip
    if not names:
        return ""
    listed = ", ".join(dict.fromkeys(names))
    return f" (environment variable {listed} {'is' if len(names) == 1 else 'are'} not set)"

