"""The plugin module named by the ``polarinterp`` entry point (``pyproject.toml``).

polarinterp calls each ``polarinterp_*`` hook below (``docs/plugins.md`` lists every hook
with its signature; a misspelt one makes the plugin fail to load, with a suggestion).
Registration hooks yield frozen records; the factories are classes, imported here but
instantiated only when a config selects them.
"""

from __future__ import annotations

from collections.abc import Iterator

from polarinterp import hookimpl
from polarinterp.records import BackendRecord, StageRecord

from polarinterp_template.backend import TemplateLP
from polarinterp_template.stage import TemplateMatcher

#: The polarinterp plugin API this plugin is written for (refused by an incompatible
#: polarinterp, with one line saying why: ``docs/plugins.md``, "Compatibility").
POLARINTERP_API = "1.1"


@hookimpl
def polarinterp_register_backends() -> Iterator[BackendRecord]:
    """The lp backend ``template``."""
    yield BackendRecord.from_class(TemplateLP)


@hookimpl
def polarinterp_register_stages() -> Iterator[StageRecord]:
    """The matcher ``template``."""
    yield TemplateMatcher.record()

