"""Every built-in solver backend, as classes (metadata only; nothing optional imported).

The registry imports only this module. Each class carries ``name``, ``kind``,
``capabilities``, ``requires``, ``extra`` and ``Options`` as class attributes and
``available()`` / ``missing_modules()`` classmethods (see
:class:`polarinterp.solvers.base.Backend`); optional modules (cholespy, pyamg,
highspy, cvxpy, potpourri3d, libigl) are imported only when a backend is used.
"""

from __future__ import annotations

from polarinterp.backends.geodesic_dijkstra import DijkstraGeodesic
from polarinterp.backends.geodesic_edgeflip import EdgeFlipGeodesic
from polarinterp.backends.geodesic_exact import ExactGeodesic
from polarinterp.backends.geodesic_heat import HeatGeodesic, HeatGeodesicIGL
from polarinterp.backends.geodesic_heat_native import HeatNativeGeodesic
from polarinterp.backends.lp_cvxpy import CvxpyLP
from polarinterp.backends.lp_highs import HighsIPM, HighsMILP, HighsSimplex
from polarinterp.backends.poisson_amg import AMGRugeStuben, AMGSmoothedAggregation
from polarinterp.backends.poisson_cg import ConjugateGradient, ConjugateGradientAMG
from polarinterp.backends.poisson_cholespy import Cholespy
from polarinterp.backends.poisson_scipy import ScipyDirect, ScipyMetis
from polarinterp.backends.sdp_cvxpy import SCSSDP, ClarabelSDP, CvxpySDP
from polarinterp.backends.sdp_eig import EigenSync

from polarinterp.errors import PluginError
from polarinterp.solvers.base import Backend

__all__ = ["BACKENDS", "DEFAULTS", "backends_of_kind", "get_backend"]

#: Every built-in backend class, grouped by kind, defaults first.
BACKENDS: tuple[type[Backend], ...] = (
    # poisson (scipy-metis first: the default wherever pymetis is installed)
    ScipyMetis,
    ScipyDirect,
    Cholespy,
    AMGSmoothedAggregation,
    AMGRugeStuben,
    ConjugateGradient,
    ConjugateGradientAMG,
    # lp
    HighsSimplex,
    HighsIPM,
    HighsMILP,
    CvxpyLP,
    # sdp
    SCSSDP,
    ClarabelSDP,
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

#: Default backend name per kind (Poisson: chosen from docs/backends.md benchmarks).
DEFAULTS: dict[str, str] = {
    "poisson": "scipy-direct",
    "lp": "highs-lp",
    "sdp": "scs",
    "geodesic": "heat",
}


def backends_of_kind(kind: str) -> tuple[type[Backend], ...]:
    """The built-in backend classes of one kind, in catalog order."""
    return tuple(b for b in BACKENDS if b.kind == kind)


def get_backend(kind: str, name: str) -> type[Backend]:
    """The built-in backend class ``name`` of ``kind`` (a :class:`PluginError` if unknown).

    A convenience for scripts and :func:`~polarinterp.solvers.poisson.solve_poisson`;
    pipelines resolve names through the plugin registry instead.
    """
    for b in BACKENDS:
        if b.kind == kind and b.name == name:
            return b
    names = ", ".join(b.name for b in backends_of_kind(kind)) or "none"
    raise PluginError(f"unknown {kind} backend {name!r} — choose one of: {names}")
