"""The built-in pipeline stages: one plugin registering every implementation below.

One module per stage kind (installed as ``polarinterp.plugins``); each holds that stage's
implementations *and their numerics*, so a config name leads to its equation in one
file. The contract (interface, problem and result types) is in
:mod:`polarinterp.stages`; math shared by several stages is in
:mod:`polarinterp.numerics`.

=======================  ==============================  ===============================
stage (config key)       default                         alternatives
=======================  ==============================  ===============================
preprocessor             ``polar``
matcher                  ``lp``                          ``milp`` (paper), ``cvxpy``,
                                                         ``flow``
splatter                 ``geodesic``
boundary_optimizer       ``exact``                       ``cg`` (paper)
generator_solver         ``dp``                          ``greedy`` (paper), ``fixed``
detail_interpolator      ``closed``                      ``cg`` (paper)
reconstructor            ``tree``                        ``lsq`` (paper)
synchronizer             ``chain``                       ``sdp`` (paper), ``eigen``
magnitude_interpolator   ``log``                         ``linear``
=======================  ==============================  ===============================

Defaults (``priority`` :data:`DEFAULT_PRIORITY`) are the fast exact choices; the paper's
are selectable by name (``configs/paper.yaml``). The registry registers this module as
an ordinary pluggy plugin (:data:`polarinterp.registry.BUILTIN_PLUGINS`).
"""

from __future__ import annotations

from collections.abc import Iterator

from polarinterp.plugins.boundary_optimizer import CGBoundaryOptimizer, ExactBoundaryOptimizer
from polarinterp.plugins.detail_interpolator import (
    CGDetailInterpolator,
    ClosedDetailInterpolator,
)
from polarinterp.plugins.generator_solver import (
    DPGeneratorSolver,
    FixedGeneratorSolver,
    GreedyGeneratorSolver,
)
from polarinterp.plugins.magnitude_interpolator import (
    LinearMagnitudeInterpolator,
    LogMagnitudeInterpolator,
)
from polarinterp.plugins.matcher import CvxpyMatcher, FlowMatcher, LPMatcher, MILPMatcher
from polarinterp.plugins.preprocessor import PolarPreprocessor
from polarinterp.plugins.reconstructor import LSQReconstructor, TreeReconstructor
from polarinterp.plugins.splatter import GeodesicSplatter
from polarinterp.plugins.synchronizer import (
    ChainSynchronizer,
    EigenSynchronizer,
    SDPSynchronizer,
)

from polarinterp.hookspecs import hookimpl
from polarinterp.records import StageRecord
from polarinterp.stages import Stage

__all__ = ["BUILTIN_STAGES", "DEFAULT_PRIORITY", "polarinterp_register_stages"]

#: Priority of the default implementation of each stage (others: 0).
DEFAULT_PRIORITY = 10

#: Every built-in stage implementation, in pipeline order: ``(class, is_default)``.
BUILTIN_STAGES: tuple[tuple[type[Stage], bool], ...] = (
    (PolarPreprocessor, True),
    (LPMatcher, True),
    (MILPMatcher, False),
    (CvxpyMatcher, False),
    (FlowMatcher, False),
    (GeodesicSplatter, True),
    (ExactBoundaryOptimizer, True),
    (CGBoundaryOptimizer, False),
    (DPGeneratorSolver, True),
    (GreedyGeneratorSolver, False),
    (FixedGeneratorSolver, False),
    (ClosedDetailInterpolator, True),
    (CGDetailInterpolator, False),
    (TreeReconstructor, True),
    (LSQReconstructor, False),
    (ChainSynchronizer, True),
    (EigenSynchronizer, False),
    (SDPSynchronizer, False),
    (LogMagnitudeInterpolator, True),
    (LinearMagnitudeInterpolator, False),
)


@hookimpl
def polarinterp_register_stages() -> Iterator[StageRecord]:
    """Yield one record per built-in stage implementation (defaults at higher priority)."""
    for cls, default in BUILTIN_STAGES:
        yield cls.record(priority=DEFAULT_PRIORITY if default else 0)
