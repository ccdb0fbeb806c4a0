"""polarinterp's built-in plugin: the solver backends of the catalog.

Built-ins are ordinary pluggy plugins: :func:`polarinterp.registry.get_plugin_manager`
imports every module in :data:`BUILTIN_PLUGINS` and registers it. The pipeline's
stage implementations (issue 4) are added by appending their plugin module here,
e.g. ``"polarinterp.plugins.stages"``, whose ``polarinterp_register_stages`` hook
yields :class:`~polarinterp.records.StageRecord` s.
"""

from __future__ import annotations

from collections.abc import Iterator

from polarinterp.hookspecs import hookimpl
from polarinterp.records import BackendRecord

__all__ = ["BUILTIN_PLUGINS", "polarinterp_register_backends"]

#: Modules registered as built-in plugins, in this order (their order is the
#: tie-break for defaults: earlier wins).
BUILTIN_PLUGINS: tuple[str, ...] = ("polarinterp.plugins_builtin",)


@hookimpl
def polarinterp_register_backends() -> Iterator[BackendRecord]:
    """Yield one record per class in :data:`polarinterp.backends.catalog.BACKENDS`.

    The catalog's order is the preference order for defaults within a kind.
    Nothing optional is imported: each class checks its modules with ``find_spec``.
    """
    from polarinterp.backends.catalog import BACKENDS

    for cls in BACKENDS:
        yield BackendRecord.from_class(cls)
