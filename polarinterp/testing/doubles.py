"""Test doubles: a small plugin with fake backends and stages, for registry and
config tests (yours and polarinterp's).

The doubles follow the records contract but compute nothing useful: use them to
test names, options, capabilities, availability and defaults without real solvers.

=================  ============  ====================================================
record             kind/stage    what it exercises
=================  ============  ====================================================
double-lp          lp            capabilities ``{"lp"}``
double-milp        lp            capabilities ``{"lp", "milp"}``
double-missing     lp            ``requires`` a module that does not exist (extra "fast")
double-direct      poisson       options ``tolerance: float``
double-geodesic    geodesic      capabilities ``{"distances", "paths"}``
double-sdp         sdp
double (matcher)   matcher       ``backend_kind="lp"``; option ``integer: bool`` needs
                                 ``"milp"``; ``uses=("geodesic",)``
double-milp        matcher       ``required_capabilities={"milp"}``
double (sync)      synchronizer  no backend; option ``iterations: int``
=================  ============  ====================================================
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from polarinterp.hookspecs import hookimpl
from polarinterp.records import BackendRecord, StageRecord
from polarinterp.stages.matcher import Matcher, Matching, MatchingProblem
from polarinterp.stages.synchronizer import (
    Synchronization,
    SynchronizationProblem,
    Synchronizer,
)

__all__ = ["MISSING_MODULE", "DoubleBackend", "DoublesPlugin"]

#: A module name that is never installed.
MISSING_MODULE = "polarinterp_double_missing_module"


class DoubleBackend:
    """A backend double: remembers its name, kind and options."""

    def __init__(self, name: str, kind: str, options: BaseModel) -> None:
        self.name = name
        self.kind = kind
        self.options = options


class DirectOptions(BaseModel):
    """Options of ``double-direct``."""

    model_config = ConfigDict(extra="forbid")
    tolerance: float = Field(default=1e-10, gt=0)


class MatcherOptions(BaseModel):
    """Options of the ``double`` matcher."""

    model_config = ConfigDict(extra="forbid")
    integer: bool = False
    tolerance: float = 1e-9


class SyncOptions(BaseModel):
    """Options of the ``double`` synchronizer."""

    model_config = ConfigDict(extra="forbid")
    iterations: int = Field(default=100, ge=1)


class DoubleMatcher(Matcher):
    """Matcher double (does not solve anything)."""

    name = "double"
    Options = MatcherOptions
    backend_kind = "lp"
    uses = ("geodesic",)

    def match(self, problem: MatchingProblem) -> Matching:
        """Not a real matcher."""
        raise NotImplementedError("DoubleMatcher is a test double")


class DoubleSync(Synchronizer):
    """Synchronizer double (does not solve anything)."""

    name = "double"
    Options = SyncOptions

    def synchronize(self, problem: SynchronizationProblem) -> Synchronization:
        """Not a real synchronizer."""
        raise NotImplementedError("DoubleSync is a test double")


def _backend(name: str, kind: str, **kw: Any) -> BackendRecord:
    return BackendRecord(
        name=name, kind=kind, factory=lambda opts: DoubleBackend(name, kind, opts), **kw
    )


class DoublesPlugin:
    """The doubles as one pluggy plugin object (register an instance)."""

    @hookimpl
    def polarinterp_register_backends(self) -> Iterator[BackendRecord]:
        """The backend doubles."""
        yield _backend("double-lp", "lp", capabilities={"lp"})
        yield _backend("double-milp", "lp", capabilities={"lp", "milp"})
        yield _backend("double-missing", "lp", capabilities={"lp", "milp"},
                       requires=(MISSING_MODULE,), extra="fast")
        yield _backend("double-direct", "poisson", options_model=DirectOptions,
                       capabilities={"complex"})
        yield _backend("double-geodesic", "geodesic", capabilities={"distances", "paths"})
        yield _backend("double-sdp", "sdp")

    @hookimpl
    def polarinterp_register_stages(self) -> Iterator[StageRecord]:
        """The stage doubles."""
        yield DoubleMatcher.record(
            capabilities_for=lambda o: frozenset({"milp"}) if o.integer else frozenset()
        )
        yield DoubleMatcher.record(name="double-milp", required_capabilities={"milp"})
        yield DoubleSync.record()


def backends_of(stage: Any) -> Mapping[str, Any]:
    """The backends a built double stage holds (for assertions)."""
    return dict(stage.backends)


def write_fake_distribution(
    root: str | Path,
    name: str,
    version: str,
    entry_points: Mapping[str, str],
    files: Mapping[str, str] | None = None,
    group: str = "polarinterp",
) -> Path:
    """Write an installed-looking distribution (``*.dist-info``) under ``root``.

    Put ``root`` on ``sys.path`` (and call :func:`importlib.invalidate_caches`) and
    :mod:`importlib.metadata` discovers its entry points, exactly as for a
    pip-installed package — without pip, network or a build.

    Parameters
    ----------
    root : path
        Directory to write into (created if needed).
    name, version : str
        Distribution name and version (``METADATA``).
    entry_points : mapping of str to str
        ``{entry point name: "module" or "module:attr"}`` in ``group``.
    files : mapping of str to str, optional
        Extra files relative to ``root`` (e.g. ``{"myplugin.py": "..."}``).
    group : str, default "polarinterp"

    Returns
    -------
    Path
        The ``.dist-info`` directory.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    for rel, text in (files or {}).items():
        target = root / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    info = root / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n", encoding="utf-8"
    )
    lines = [f"[{group}]"] + [f"{k} = {v}" for k, v in entry_points.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    importlib.invalidate_caches()
    return info
