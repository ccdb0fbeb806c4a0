"""The plugin module named by the ``polarinterp`` entry point.

polarinterp calls each ``polarinterp_*`` hook below (see docs/plugins.md for every
hook and its signature). Registration hooks yield frozen records; the factories are
classes, imported here but instantiated only when a config selects them.
"""

from __future__ import annotations

from collections.abc import Iterator

from polarinterp import hookimpl
from polarinterp.records import BackendRecord, StageRecord
from polarinterp_template.backend import ScipyLinprog
from polarinterp_template.stage import TransportMatcher


@hookimpl
def polarinterp_register_backends() -> Iterator[BackendRecord]:
    """The ``scipy-linprog`` lp backend."""
    yield BackendRecord.from_class(ScipyLinprog)


@hookimpl
def polarinterp_register_stages() -> Iterator[StageRecord]:
    """The ``template-transport`` matcher."""
    yield TransportMatcher.record()
