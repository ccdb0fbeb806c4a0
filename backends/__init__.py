"""The built-in solver backends: one plugin registering every class below.

One module per family — ``poisson_*``, ``lp_*``, ``sdp_*``, ``geodesic_*`` — each holding
backend classes that implement a backend kind of :mod:`polarinterp.backend_kinds`
(installed as ``polarinterp.backends``). :data:`BUILTIN_BACKENDS` lists them all, in
preference order for defaults within a kind; the registry registers this module as an
ordinary pluggy plugin. Importing it imports no optional solver module: each class checks
its modules with ``find_spec`` and imports them only when used. See ``docs/backends.md``.
"""

from __future__ import annotations

from collections.abc import Iterator

from polarinterp.backends.geodesic_dijkstra import DijkstraGeodesic
from polarinterp.backends.geodesic_edgeflip import EdgeFlipGeodesic
from polarinterp.backends.geodesic_exact import ExactGeodesic
from polarinterp.backends.geodesic_heat import HeatGeodesic, HeatGeodesicIGL
from polarinterp.backends.geodesic_heat_native import HeatNativeGeodesic
from polarinterp.backends.lp_cvxpy import CvxpyLP
from polarinterp.backends.lp_highs import HighsIPM, HighsMILP, HighsSimplex
from polarinterp.backends.sdp_cvxpy import SCSSDP, ClarabelSDP, CvxpySDP
from polarinterp.backends.sdp_eig import EigenSync
from polarinterp.backends.sdp_ipm import IPMSDP

from polarinterp.backend_kinds.base import Backend
from polarinterp.errors import PluginError
from polarinterp.hookspecs import hookimpl
from polarinterp.mesh.factor import poisson_backends
from polarinterp.records import BackendRecord

__all__ = [
    "BUILTIN_BACKENDS",
    "backends_of_kind",
    "get_backend",
    "polarinterp_register_backends",
]

#: Every built-in backend class, grouped by kind, defaults first.
BUILTIN_BACKENDS: tuple[type[Backend], ...] = (
    # poisson, in the one preference order (scipy-metis first: the default wherever
    # pymetis is installed); TriMesh's default follows the same rule
    *poisson_backends(),
    # lp
    HighsSimplex,
    HighsIPM,
    HighsMILP,
    CvxpyLP,
    # sdp
    SCSSDP,
    ClarabelSDP,
    IPMSDP,
    CvxpySDP,
    EigenSync,
    # geodesic
    HeatGeodesic,
    HeatGeodesicIGL,
    HeatNativeGeodesic,
    ExactGeodesic,
    EdgeFlipGeodesic,
    DijkstraGeodesic,
)


def backends_of_kind(kind: str) -> tuple[type[Backend], ...]:
    """The built-in backend classes of one kind, in :data:`BUILTIN_BACKENDS` order."""
    return tuple(b for b in BUILTIN_BACKENDS if b.kind == kind)


def get_backend(kind: str, name: str) -> type[Backend]:
    """The built-in backend class ``name`` of ``kind`` (a :class:`PluginError` if unknown).

    A convenience for scripts; pipelines resolve names through the plugin registry.
    """
    for b in BUILTIN_BACKENDS:
        if b.kind == kind and b.name == name:
            return b
    names = ", ".join(b.name for b in backends_of_kind(kind)) or "none"
    raise PluginError(f"unknown {kind} backend {name!r} — choose one of: {names}")


@hookimpl
def polarinterp_register_backends() -> Iterator[BackendRecord]:
    """Yield one record per class in :data:`BUILTIN_BACKENDS` (nothing optional imported)."""
    for cls in BUILTIN_BACKENDS:
        yield BackendRecord.from_class(cls)
