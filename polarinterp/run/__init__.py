"""``polarinterp run``: the stage-driven runner, its output files and its report.

* :mod:`polarinterp.run.runner` — :func:`run_config` (config → frames, every stage
  called through its interface) and :func:`run_stages` (the core, no config);
* :mod:`polarinterp.run.outputs` — ``field.npz``, ``singularities.json``,
  ``report.json`` and ``frames/*.rawfield`` (the output contract of issue 4);
* :mod:`polarinterp.run.report` — the report's plain data;
* :mod:`polarinterp.run.example` — the built-in example config (no files needed).
"""

from polarinterp.run.outputs import write_outputs
from polarinterp.run.report import build_report
from polarinterp.run.runner import RunResult, run_config, run_stages

__all__ = ["RunResult", "build_report", "run_config", "run_stages", "write_outputs"]
