"""Built-in plugin registering every pipeline stage implementation (issue 4).

Defaults (highest ``priority``) are the fast exact choices; the paper's are selectable
by name:

=======================  ==============  ==========================
stage                    default         alternatives
=======================  ==============  ==========================
preprocessor             ``polar``
matcher                  ``lp``          ``milp`` (paper), ``cvxpy``, ``flow``
splatter                 ``geodesic``
boundary_optimizer       ``exact``       ``cg`` (paper)
generator_solver         ``dp``          ``greedy`` (paper), ``fixed``
detail_interpolator      ``closed``      ``cg`` (paper)
reconstructor            ``tree``        ``lsq`` (paper)
synchronizer             ``chain``       ``sdp`` (paper), ``eigen``
magnitude_interpolator   ``log``         ``linear``
=======================  ==============  ==========================
"""

from __future__ import annotations

from collections.abc import Iterator

from polarinterp.plugins.boundary import CGBoundary, ExactBoundary
from polarinterp.plugins.detail import CGDetail, ClosedDetail
from polarinterp.plugins.generators import DPGenerators, FixedGenerators, GreedyGenerators
from polarinterp.plugins.magnitudes import LinearMagnitudes, LogMagnitudes
from polarinterp.plugins.matcher import CvxpyMatcher, FlowMatcher, LPMatcher, MILPMatcher
from polarinterp.plugins.preprocessor import PolarPreprocessor
from polarinterp.plugins.reconstructor import LSQReconstructor, TreeReconstructor
from polarinterp.plugins.splatter import GeodesicSplatter
from polarinterp.plugins.synchronizer import ChainSync, EigenSynchronizer, SDPSynchronizer

from polarinterp.hookspecs import hookimpl
from polarinterp.records import StageRecord
from polarinterp.stages import Stage

__all__ = ["DEFAULT_PRIORITY", "STAGE_CLASSES", "polarinterp_register_stages"]

#: Priority of the default implementation of each stage (others: 0).
DEFAULT_PRIORITY = 10

#: (class, is_default) in registration order.
STAGE_CLASSES: tuple[tuple[type[Stage], bool], ...] = (
    (PolarPreprocessor, True),
    (LPMatcher, True),
    (MILPMatcher, False),
    (CvxpyMatcher, False),
    (FlowMatcher, False),
    (GeodesicSplatter, True),
    (ExactBoundary, True),
    (CGBoundary, False),
    (DPGenerators, True),
    (GreedyGenerators, False),
    (FixedGenerators, False),
    (ClosedDetail, True),
    (CGDetail, False),
    (TreeReconstructor, True),
    (LSQReconstructor, False),
    (ChainSync, True),
    (EigenSynchronizer, False),
    (SDPSynchronizer, False),
    (LogMagnitudes, True),
    (LinearMagnitudes, False),
)


@hookimpl
def polarinterp_register_stages() -> Iterator[StageRecord]:
    """Yield one record per built-in stage implementation (defaults at higher priority)."""
    for cls, default in STAGE_CLASSES:
        yield cls.record(priority=DEFAULT_PRIORITY if default else 0)
