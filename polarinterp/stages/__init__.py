"""Stage interfaces of the interpolation pipeline (§4–§9).

Each stage kind of :data:`polarinterp.records.STAGE_KINDS` has an abstract base
class here, with plain-data (frozen dataclasses of numpy arrays) inputs and outputs.
Implementations subclass it, set ``name`` / ``Options`` / backend needs, and register
``Cls.record()`` from a ``polarinterp_register_stages`` hook.
"""

from __future__ import annotations

from polarinterp.stages.base import Stage, to_arrays
from polarinterp.stages.boundary_optimizer import (
    BoundaryOptimizer,
    BoundaryProblem,
    PotentialSequence,
)
from polarinterp.stages.detail_interpolator import (
    DetailInterpolator,
    DetailProblem,
    DetailSequence,
)
from polarinterp.stages.generator_solver import (
    GeneratorProblem,
    GeneratorSequence,
    GeneratorSolver,
)
from polarinterp.stages.magnitude_interpolator import (
    MagnitudeInterpolator,
    MagnitudeProblem,
    MagnitudeSequence,
)
from polarinterp.stages.matcher import Matcher, Matching, MatchingProblem, Sites
from polarinterp.stages.preprocessor import KeyframeField, PolarKeyframe, Preprocessor
from polarinterp.stages.reconstructor import FrameVectors, ReconstructionProblem, Reconstructor
from polarinterp.stages.splatter import CurvatureSchedule, SplatProblem, Splatter
from polarinterp.stages.synchronizer import (
    Synchronization,
    SynchronizationProblem,
    Synchronizer,
)

__all__ = [
    "STAGE_INTERFACES",
    "BoundaryOptimizer",
    "BoundaryProblem",
    "CurvatureSchedule",
    "DetailInterpolator",
    "DetailProblem",
    "DetailSequence",
    "FrameVectors",
    "GeneratorProblem",
    "GeneratorSequence",
    "GeneratorSolver",
    "KeyframeField",
    "MagnitudeInterpolator",
    "MagnitudeProblem",
    "MagnitudeSequence",
    "Matcher",
    "Matching",
    "MatchingProblem",
    "PolarKeyframe",
    "PotentialSequence",
    "Preprocessor",
    "ReconstructionProblem",
    "Reconstructor",
    "Sites",
    "SplatProblem",
    "Splatter",
    "Stage",
    "Synchronization",
    "SynchronizationProblem",
    "Synchronizer",
    "to_arrays",
]

#: Stage kind → interface class (keys equal :data:`polarinterp.records.STAGE_KINDS`).
STAGE_INTERFACES: dict[str, type[Stage]] = {
    cls.stage: cls
    for cls in (
        Preprocessor,
        Matcher,
        Splatter,
        BoundaryOptimizer,
        GeneratorSolver,
        DetailInterpolator,
        Reconstructor,
        Synchronizer,
        MagnitudeInterpolator,
    )
}
