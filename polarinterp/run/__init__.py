"""Running the pipeline: YAML config or Python API → stages → :class:`Result` → files.

==================  ==============================================================
module              what it holds
==================  ==============================================================
``runner``          :func:`run_config` (what ``polarinterp run`` does) and
                    :func:`run_stages` (the glue between stages)
``api``             :func:`interpolate` / :func:`interpolate_keyframes` (Python)
``assembly``        :func:`assemble`: the one stage assembly (backends once, stages, the mesh)
``keyframes``       reading and designing keyframes
``prefetch``        the mesh's factorisations built on a second thread meanwhile
``result``          :class:`Result` and :class:`Segment`
``metrics``         quality metrics of a run and of the linear baseline
``baseline``        the Fig. 18 linear baseline
``outputs``         ``field.npz``, ``singularities.json``, ``report.json``
``report``          the plain data of ``report.json``
==================  ==============================================================
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from polarinterp.run.api import PAPER, interpolate, interpolate_keyframes
    from polarinterp.run.assembly import Assembly, assemble, build_mesh
    from polarinterp.run.metrics import baseline_metrics, evaluate
    from polarinterp.run.outputs import write_outputs
    from polarinterp.run.report import build_report
    from polarinterp.run.result import Result, Segment
    from polarinterp.run.runner import run_config, run_stages

#: Each public name → its module, imported on first use (PEP 562): ``import
#: polarinterp.run.timing`` (the CLI's start-up clock) loads no runner, mesh or scipy.
_WHERE = {
    "PAPER": "api",
    "interpolate": "api",
    "interpolate_keyframes": "api",
    "Assembly": "assembly",
    "assemble": "assembly",
    "build_mesh": "assembly",
    "baseline_metrics": "metrics",
    "evaluate": "metrics",
    "write_outputs": "outputs",
    "build_report": "report",
    "Result": "result",
    "Segment": "result",
    "run_config": "runner",
    "run_stages": "runner",
}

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


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(f"polarinterp.run.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
