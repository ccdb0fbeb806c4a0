"""Running the pipeline: YAML config or Python API → stages → :class:`Result` → files.

==================  ==============================================================
module              what it holds
==================  ==============================================================
``runner``          :func:`run_config` (what ``polarinterp run`` does) and
                    :func:`run_stages` (the glue between stages)
``api``             :func:`interpolate` / :func:`interpolate_keyframes` (Python)
``assemble``        the one stage assembly (backends once, stages, the mesh)
``keyframes``       reading and designing keyframes
``result``          :class:`Result` and :class:`Segment`
``metrics``         quality metrics of a run and of the linear baseline
``baseline``        the Fig. 18 linear baseline
``outputs``         ``field.npz``, ``singularities.json``, ``report.json``
``report``          the plain data of ``report.json``
==================  ==============================================================
"""

from __future__ import annotations

from polarinterp.run.api import PAPER, interpolate, interpolate_keyframes
from polarinterp.run.assemble import Assembly, assemble, build_mesh
from polarinterp.run.metrics import baseline_metrics, evaluate
from polarinterp.run.outputs import write_outputs
from polarinterp.run.report import build_report
from polarinterp.run.result import Result, Segment
from polarinterp.run.runner import run_config, run_stages

__all__ = [
    "PAPER",
    "Assembly",
    "Result",
    "Segment",
    "assemble",
    "baseline_metrics",
    "build_mesh",
    "build_report",
    "evaluate",
    "interpolate",
    "interpolate_keyframes",
    "run_config",
    "run_stages",
    "write_outputs",
]
