r"""HiGHS through its own Python API (``highspy.Highs``): simplex, interior point, MIP.

Solves the (MI)LP of :mod:`polarinterp.backend_kinds.lp`,
:math:`\min c^\top x` s.t. :math:`A_{eq}x=b_{eq}`, :math:`A_{ub}x\le b_{ub}`,
:math:`\ell\le x\le u` (and integrality for ``"highs-milp"``), by passing one
column-wise ``HighsLp`` with ``Highs.passModel`` and running silently
(``output_flag = False``).

HiGHS may answer ``kUnboundedOrInfeasible`` after presolve; the backend then
re-runs once without presolve to report ``infeasible`` or ``unbounded`` honestly.
"""

from __future__ import annotations

import os
import sys
from typing import Any, ClassVar, Literal

import numpy as np
import scipy.sparse as sp
from pydantic import BaseModel, ConfigDict, Field

from polarinterp.backend_kinds.lp import LinearProgram, LPProblem, LPResult
from polarinterp.errors import SolverError
from polarinterp.status import SolveStatus, from_highs, highs_status_name

__all__ = ["HighsIPM", "HighsMILP", "HighsSimplex"]


class HighsLPOptions(BaseModel):
    """Options of the continuous HiGHS backends.

    Attributes
    ----------
    presolve : bool
    time_limit : float or None
        Seconds; ``None`` for no limit.
    primal_feasibility_tolerance, dual_feasibility_tolerance : float
    threads : int
        ``0`` lets HiGHS choose.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    presolve: bool = True
    time_limit: float | None = Field(None, gt=0)
    primal_feasibility_tolerance: float = Field(1e-7, gt=0)
    dual_feasibility_tolerance: float = Field(1e-7, gt=0)
    threads: int = Field(0, ge=0, le=4096)


class HighsIPMOptions(HighsLPOptions):
    """Options of :class:`HighsIPM`; ``crossover`` gives a vertex (basic) solution."""

    crossover: bool = True


class HighsMILPOptions(HighsLPOptions):
    """Options of :class:`HighsMILP`.

    Attributes
    ----------
    mip_rel_gap : float
        Relative optimality gap at which branch-and-bound stops.
    mip_feasibility_tolerance : float
        Integrality tolerance.
    """

    mip_rel_gap: float = Field(1e-9, ge=0)
    mip_feasibility_tolerance: float = Field(1e-7, gt=0)


_BANNER_SHOWN = False


def _new_highs(highspy: Any) -> Any:
    """A ``Highs`` instance; the copyright banner HiGHS prints to fd 1 on the first
    construction in a process is sent to ``/dev/null`` (output must be silent)."""
    global _BANNER_SHOWN
    if _BANNER_SHOWN:
        return highspy.Highs()
    _BANNER_SHOWN = True
    try:
        sys.stdout.flush()
        fd = sys.__stdout__.fileno() if sys.__stdout__ is not None else 1
        saved = os.dup(fd)
    except (OSError, ValueError, AttributeError):
        return highspy.Highs()  # no real stdout to redirect: accept the banner
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            return highspy.Highs()
    finally:
        os.dup2(saved, fd)
        os.close(saved)


class _HighsBase(LinearProgram):
    requires: ClassVar[tuple[str, ...]] = ("highspy",)
    extra: ClassVar[str | None] = "highspy"
    _solver_option: ClassVar[Literal["simplex", "ipm", "choose"]] = "simplex"

    def _settings(self) -> dict[str, Any]:
        o = self.options
        s: dict[str, Any] = {
            "output_flag": False,
            "presolve": "on" if o.presolve else "off",
            "solver": self._solver_option,
            "primal_feasibility_tolerance": o.primal_feasibility_tolerance,
            "dual_feasibility_tolerance": o.dual_feasibility_tolerance,
        }
        if o.time_limit is not None:
            s["time_limit"] = float(o.time_limit)
        if o.threads:
            s["threads"] = int(o.threads)
        return s

    def _model(self, highspy: Any, prob: LPProblem) -> Any:
        inf = highspy.kHighsInf
        A = sp.vstack([prob.A_eq, prob.A_ub]).tocsc()
        A.sort_indices()
        lp = highspy.HighsLp()
        lp.num_col_ = prob.n
        lp.num_row_ = A.shape[0]
        lp.col_cost_ = prob.c
        lp.col_lower_ = np.where(np.isneginf(prob.lb), -inf, prob.lb)
        lp.col_upper_ = np.where(np.isposinf(prob.ub), inf, prob.ub)
        lp.row_lower_ = np.concatenate([prob.b_eq, np.full(prob.b_ub.size, -inf)])
        lp.row_upper_ = np.concatenate([prob.b_eq, prob.b_ub])
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.num_col_ = prob.n
        lp.a_matrix_.num_row_ = A.shape[0]
        lp.a_matrix_.start_ = A.indptr.astype(np.int32)
        lp.a_matrix_.index_ = A.indices.astype(np.int32)
        lp.a_matrix_.value_ = A.data
        if prob.is_mip:
            lp.integrality_ = [
                highspy.HighsVarType.kInteger if f else highspy.HighsVarType.kContinuous
                for f in prob.integrality  # type: ignore[union-attr]
            ]
        return lp

    def _run(self, highspy: Any, prob: LPProblem, settings: dict[str, Any]) -> Any:
        h = _new_highs(highspy)
        h.silent()
        for key, value in settings.items():
            st = h.setOptionValue(key, value)
            if st == highspy.HighsStatus.kError:
                raise SolverError(
                    f"lp backend '{self.name}': HiGHS rejected option {key}={value!r}"
                )
        st = h.passModel(self._model(highspy, prob))
        if st == highspy.HighsStatus.kError:
            raise SolverError(f"lp backend '{self.name}': HiGHS rejected the model (passModel)")
        h.run()
        return h

    def _solve(self, prob: LPProblem) -> LPResult:
        highspy = self._import("highspy")
        settings = self._settings()
        h = self._run(highspy, prob, settings)
        model_status = h.getModelStatus()
        raw = highs_status_name(model_status)
        if raw == "kUnboundedOrInfeasible" and settings["presolve"] == "on":
            h = self._run(highspy, prob, {**settings, "presolve": "off"})
            model_status = h.getModelStatus()
            raw = (
                "kUnboundedOrInfeasible (presolve), "
                f"{highs_status_name(model_status)} (no presolve)"
            )
        status = from_highs(model_status)
        x = None
        obj = float("nan")
        if status in (SolveStatus.OPTIMAL, SolveStatus.ITERATION_LIMIT, SolveStatus.TIME_LIMIT):
            sol = h.getSolution()
            if sol.value_valid and prob.n:
                x = np.asarray(sol.col_value, dtype=np.float64)
                obj = float(prob.c @ x)
            elif prob.n == 0:
                x, obj = np.zeros(0), 0.0
        return LPResult(
            status=status, x=x, objective=obj, raw_status=raw, solver=self.name, time=0.0
        )


class HighsSimplex(_HighsBase):
    """HiGHS dual simplex (vertex solutions: integral on totally unimodular problems).

    Capabilities: ``lp``.
    """

    options: HighsLPOptions

    name: ClassVar[str] = "highs-lp"
    capabilities: ClassVar[frozenset[str]] = frozenset({"lp"})
    Options: ClassVar[type[BaseModel]] = HighsLPOptions
    _solver_option: ClassVar[Literal["simplex", "ipm", "choose"]] = "simplex"


class HighsIPM(_HighsBase):
    """HiGHS interior point (IPX), with crossover to a vertex by default.

    Capabilities: ``lp``.
    """

    name: ClassVar[str] = "highs-ipm"
    capabilities: ClassVar[frozenset[str]] = frozenset({"lp"})
    Options: ClassVar[type[BaseModel]] = HighsIPMOptions
    options: HighsIPMOptions
    _solver_option: ClassVar[Literal["simplex", "ipm", "choose"]] = "ipm"

    def _settings(self) -> dict[str, Any]:
        s = super()._settings()
        s["run_crossover"] = "on" if self.options.crossover else "off"
        return s


class HighsMILP(_HighsBase):
    """HiGHS branch-and-cut MIP solver (also solves plain LPs).

    Capabilities: ``lp``, ``milp``.
    """

    name: ClassVar[str] = "highs-milp"
    capabilities: ClassVar[frozenset[str]] = frozenset({"lp", "milp"})
    Options: ClassVar[type[BaseModel]] = HighsMILPOptions
    options: HighsMILPOptions
    _solver_option: ClassVar[Literal["simplex", "ipm", "choose"]] = "choose"

    def _settings(self) -> dict[str, Any]:
        s = super()._settings()
        s["mip_rel_gap"] = float(self.options.mip_rel_gap)
        s["mip_feasibility_tolerance"] = float(self.options.mip_feasibility_tolerance)
        return s
