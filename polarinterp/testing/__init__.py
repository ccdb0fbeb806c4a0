"""Conformance kit for polarinterp plugins: problem factories and checks.

Plugin authors import it in their own tests (see ``examples/plugin-template``)::

    from polarinterp.testing import check_plugin, check_backend, check_matcher

Every built-in backend passes these checks. :mod:`polarinterp.testing.doubles`
holds minimal test-double plugins for registry/config tests;
:mod:`polarinterp.testing.indices` and :mod:`polarinterp.testing.keyframes` draw random,
well-separated index sets and keyframes (tests and benchmarks).
"""

from __future__ import annotations

from polarinterp.testing.checks import (
    ConformanceError,
    check_backend,
    check_backend_class,
    check_backend_record,
    check_geodesic_backend,
    check_lp_backend,
    check_magnitude_interpolator,
    check_matcher,
    check_plugin,
    check_poisson_backend,
    check_pure_result,
    check_sdp_backend,
    check_stage,
    check_stage_record,
    check_synchronizer,
)
from polarinterp.testing.indices import separated_indices, separated_vertices
from polarinterp.testing.keyframes import random_keyframe
from polarinterp.testing.problems import (
    GeodesicCase,
    PoissonCase,
    SyncCase,
    TransportCase,
    flat_grid_mesh,
    geodesic_case,
    grid_laplacian,
    matching_problem,
    poisson_case,
    reference_transport_objective,
    sync_case,
    transport_case,
)

__all__ = [
    "ConformanceError",
    "GeodesicCase",
    "PoissonCase",
    "SyncCase",
    "TransportCase",
    "check_backend",
    "check_backend_class",
    "check_backend_record",
    "check_geodesic_backend",
    "check_lp_backend",
    "check_magnitude_interpolator",
    "check_matcher",
    "check_plugin",
    "check_poisson_backend",
    "check_pure_result",
    "check_sdp_backend",
    "check_stage",
    "check_stage_record",
    "check_synchronizer",
    "flat_grid_mesh",
    "geodesic_case",
    "grid_laplacian",
    "matching_problem",
    "poisson_case",
    "random_keyframe",
    "reference_transport_objective",
    "separated_indices",
    "separated_vertices",
    "sync_case",
    "transport_case",
]
