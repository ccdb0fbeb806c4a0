"""A pytest plugin: the conformance kit on every entry point of an installed distribution.

Opt-in (it is not registered through a ``pytest11`` entry point, so it never loads
polarinterp — numpy, scipy, pydantic — into other projects' test sessions)::

    pytest -p polarinterp.testing.pytest_plugin --polarinterp-dist=my-dist

or, in a plugin package's ``pyproject.toml`` (``polarinterp new-plugin`` writes this)::

    [tool.pytest.ini_options]
    addopts = "-p polarinterp.testing.pytest_plugin --polarinterp-dist=my-dist"

For each ``--polarinterp-dist`` (repeatable) the session gets one test per entry point
that distribution declares in the ``polarinterp`` group, named
``polarinterp[<dist>:<entry point>]``. Each test loads the plugin through a fresh plugin
manager, as ``polarinterp`` itself would (import, plugin API, hooks: a failed plugin
fails the test with the registry's one-line reason), checks that the records it
registers carry this distribution as their provider, then runs
:func:`polarinterp.testing.check_plugin` on it (every record, every backend's numerical
checks, every stage kind's checks — optimality skipped for ``heuristic`` stages). A
distribution that is not installed, or declares no entry point in the group, is one
failing test saying so.
"""

from __future__ import annotations

import importlib.metadata
from typing import Any

import pytest

__all__ = ["EntryPointCheck", "pytest_addoption", "pytest_collection_modifyitems"]

_GROUP = "polarinterp"


def pytest_addoption(parser: pytest.Parser) -> None:
    """``--polarinterp-dist DIST`` (repeatable)."""
    group = parser.getgroup("polarinterp", "polarinterp conformance kit")
    group.addoption(
        "--polarinterp-dist", action="append", default=[], metavar="DIST",
        dest="polarinterp_dist",
        help="check every 'polarinterp' entry point of the installed distribution DIST "
        "with polarinterp's conformance kit (repeatable)",
    )


class EntryPointCheck(pytest.Item):
    """One entry point (or a missing distribution) of ``--polarinterp-dist``."""

    def __init__(self, *, dist: str, entry_point: Any = None, problem: str | None = None,
                 **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.dist, self.entry_point, self.problem = dist, entry_point, problem

    def runtest(self) -> None:
        """Load the entry point as the registry does, then the kit on the plugin."""
        import warnings

        from polarinterp.registry import PluginLoadWarning, get_plugin_manager
        from polarinterp.testing.base import ConformanceError
        from polarinterp.testing.checks import check_plugin

        if self.problem is not None:
            raise ConformanceError(self.problem)
        ep = self.entry_point
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PluginLoadWarning)  # reported as the failure
            pm = get_plugin_manager(builtins=False, autoload=True)
            records = [*pm.backends(), *pm.stages(), *pm.meshes()]
        failure = pm.failed.get(ep.name)
        if failure is not None:
            raise ConformanceError(str(failure))
        if not pm.has_plugin(ep.name):
            raise ConformanceError(f"{self.dist}: entry point '{ep.name}' was not loaded "
                                   "(disabled by POLARINTERP_DISABLE_PLUGINS?)")
        provider = pm.provider_of(ep.name)
        if provider.distribution != self.dist:
            raise ConformanceError(
                f"entry point '{ep.name}' is provided by {provider}, not by {self.dist}"
            )
        mine = [r for r in records if r.provider is not None and r.provider.plugin == ep.name]
        clashes = [str(c) for c in pm.conflicts()
                   if any(p.plugin == ep.name for p in c.providers)]  # fmt: skip
        if clashes:  # a name another installed plugin registers too
            raise ConformanceError("; ".join(clashes))
        if not mine:
            raise ConformanceError(f"{provider} registers no backend, stage or mesh")
        check_plugin(pm.get_plugin(ep.name))

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> Any:
        """The kit's one-line reason for conformance failures, a traceback otherwise."""
        from polarinterp.testing.base import ConformanceError

        if isinstance(excinfo.value, ConformanceError):
            return f"{self.name}: {excinfo.value}"
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self) -> tuple[Any, int | None, str]:
        """Where the check comes from (the distribution)."""
        return self.path, None, f"{self.name} (polarinterp conformance kit)"


def _entry_points(dist: str) -> tuple[list[Any], str | None]:
    try:
        d = importlib.metadata.distribution(dist)
    except importlib.metadata.PackageNotFoundError:
        return [], (f"distribution '{dist}' is not installed (pip install -e . in its "
                    "directory, or check the name in --polarinterp-dist)")
    eps = [ep for ep in d.entry_points if ep.group == _GROUP]
    if not eps:
        return [], f"distribution '{dist}' declares no entry point in the '{_GROUP}' group"
    return eps, None


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config,
                                  items: list[pytest.Item]) -> None:
    """Append one :class:`EntryPointCheck` per entry point of every ``--polarinterp-dist``."""
    for dist in config.getoption("polarinterp_dist") or []:
        eps, problem = _entry_points(dist)
        if problem is not None:
            items.append(EntryPointCheck.from_parent(
                session, name=f"polarinterp[{dist}]", dist=dist, problem=problem))
            continue
        for ep in eps:
            items.append(EntryPointCheck.from_parent(
                session, name=f"polarinterp[{dist}:{ep.name}]", dist=dist, entry_point=ep))
