"""The interpolation pipeline (§4–§9) as plain functions with dataclass results.

Stages: :mod:`~polarinterp.pipeline.matching` (§5), :mod:`~polarinterp.pipeline.splatting`
(§6.1), :mod:`~polarinterp.pipeline.boundary` (§6.2, eq. 6),
:mod:`~polarinterp.pipeline.generators` (§7), :mod:`~polarinterp.pipeline.detail` (§8),
:mod:`~polarinterp.pipeline.reconstruct` and :mod:`~polarinterp.pipeline.sync` (§9),
:mod:`~polarinterp.pipeline.magnitudes`; :func:`interpolate` runs them end to end and
:mod:`~polarinterp.pipeline.metrics` checks the result. Continuity in time:
:mod:`~polarinterp.pipeline.crossings` (generator crossings of the singularities),
:mod:`~polarinterp.pipeline.generator_switch` (where forced changes happen),
:mod:`~polarinterp.pipeline.subedge` (motion between vertices) and
:mod:`~polarinterp.pipeline.handle_pairs` (forced changes made continuous).
"""

from polarinterp.pipeline.interpolate import (
    Interpolation,
    PipelineOptions,
    interpolate,
    interpolate_keyframes,
)
from polarinterp.pipeline.metrics import baseline_metrics, evaluate

__all__ = [
    "Interpolation",
    "PipelineOptions",
    "baseline_metrics",
    "evaluate",
    "interpolate",
    "interpolate_keyframes",
]
