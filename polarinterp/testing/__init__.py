"""Conformance kit for polarinterp plugins: problem factories and checks.

Plugin authors import it in their own tests (see ``examples/plugin-template``)::

    from polarinterp.testing import check_plugin, check_backend, check_stage

Backends and whole plugins: :mod:`polarinterp.testing.checks`; the nine stage contracts:
:mod:`polarinterp.testing.stage_checks` (contracts and invariants for every
implementation, optimality unless it is ``heuristic``), on real stage inputs from
:mod:`polarinterp.testing.pipeline`. Every built-in backend and stage passes these
checks. :mod:`polarinterp.testing.doubles` holds minimal test-double plugins for
registry/config tests; :mod:`polarinterp.testing.pytest_plugin` checks every entry point
of an installed distribution (``pytest -p polarinterp.testing.pytest_plugin
--polarinterp-dist=NAME``). :mod:`polarinterp.testing.indices` and
:mod:`polarinterp.testing.keyframes` draw random, well-separated index sets and keyframes
(tests and benchmarks).
"""

from __future__ import annotations

from polarinterp.testing.checks import (
    ConformanceError,
    check_backend,
    check_backend_class,
    check_backend_record,
    check_geodesic_backend,
    check_lp_backend,
    check_plugin,
    check_poisson_backend,
    check_pure_result,
    check_sdp_backend,
    check_stage_record,
)
from polarinterp.testing.indices import separated_indices, separated_vertices
from polarinterp.testing.keyframes import random_keyframe
from polarinterp.testing.pipeline import CASES, PipelineCase, pipeline_case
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
from polarinterp.testing.stage_checks import (
    STAGE_CHECKS,
    check_boundary_optimizer,
    check_detail_interpolator,
    check_generator_solver,
    check_magnitude_interpolator,
    check_matcher,
    check_preprocessor,
    check_reconstructor,
    check_splatter,
    check_stage,
    check_synchronizer,
    generator_reference,
)

__all__ = [
    "CASES",
    "STAGE_CHECKS",
    "ConformanceError",
    "GeodesicCase",
    "PipelineCase",
    "PoissonCase",
    "SyncCase",
    "TransportCase",
    "check_backend",
    "check_backend_class",
    "check_backend_record",
    "check_boundary_optimizer",
    "check_detail_interpolator",
    "check_generator_solver",
    "check_geodesic_backend",
    "check_lp_backend",
    "check_magnitude_interpolator",
    "check_matcher",
    "check_plugin",
    "check_poisson_backend",
    "check_preprocessor",
    "check_pure_result",
    "check_reconstructor",
    "check_sdp_backend",
    "check_splatter",
    "check_stage",
    "check_stage_record",
    "check_synchronizer",
    "flat_grid_mesh",
    "generator_reference",
    "geodesic_case",
    "grid_laplacian",
    "matching_problem",
    "pipeline_case",
    "poisson_case",
    "random_keyframe",
    "reference_transport_objective",
    "separated_indices",
    "separated_vertices",
    "sync_case",
    "transport_case",
]
