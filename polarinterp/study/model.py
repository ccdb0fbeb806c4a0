"""The study-file schema (pydantic, unknown keys forbidden).

A study is a base run config and axes of dotted run-config keys; its cells are the
product of the axes (``zip`` groups vary together, ``exclude`` drops cells), each run
``repeats`` times. ``docs/study.md`` documents every key; structure is checked here,
the keys and values against the run-config schema and the registry in
:mod:`polarinterp.study.load`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = ["MAX_CELLS", "MAX_REPEATS", "STUDY_KEYS", "AxisValues", "StudyModel"]

#: Most cells a study may have (the product of its axes, before ``exclude``): each is a
#: run, and expanding them costs about 1.5 ms and 40 kB a cell — a larger sweep is split
#: into several studies.
MAX_CELLS = 10_000
#: Most timed runs per cell.
MAX_REPEATS = 1_000


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AxisValues(_Strict):
    """An axis with labels: ``{values: [...], labels: [...]}``.

    The labels name the values in the results table, the summary and the plots
    (default: the value itself for scalars, a short form for mappings and lists).
    """

    values: Annotated[list[Any], Field(min_length=1)]
    labels: list[str] | None = None

    @model_validator(mode="after")
    def _same_length(self) -> AxisValues:
        if self.labels is not None:
            if len(self.labels) != len(self.values):
                raise ValueError(
                    f"{len(self.labels)} labels for {len(self.values)} values"
                )
            if len(set(self.labels)) != len(self.labels):
                raise ValueError("labels must be distinct")
        return self


class StudyModel(_Strict):
    """A study file.

    Attributes
    ----------
    version : int
        Schema version (1).
    name : str or None
        Names the study in its outputs (default: the file's stem).
    description : str or None
    base : str or dict or None
        The run config every cell starts from: a path (relative to the study file) or
        an inline mapping. May be left out when ``base`` is an axis.
    axes : dict of str to list or AxisValues
        Dotted run-config key → its values (``stages.matcher: [lp, milp]``), in order;
        the key ``base`` varies the base config itself (paths or mappings).
    zip : list of list of str
        Groups of axes that vary together (equal lengths); each group is one factor of
        the product.
    exclude : list of dict
        Cells to drop: every key of an entry (an axis) matching its value (a value or
        label, or a list of them) drops the cell.
    seeds : int or list of int or None
        Run-config ``seed`` values as one more axis (an int ``k`` is ``0 … k-1``).
    repeats : int
        Timed runs per cell.
    warmup : {"mesh", "cell", "none"}
        Untimed first run: once per worker and mesh (``mesh``), before every cell, or never.
    cache_meshes : int
        Meshes (with operators, factorisations, prepared geodesics) each worker keeps,
        keyed by mesh content and Poisson backend; ``0``: every run builds its mesh
        (timings include preparation).
    timeout_s : float or None
        Wall-time limit per cell (all its runs), at most 1e7 s; the cell's process is
        killed.
    reference : dict
        Per axis the value (or label) speed-ups and quality deltas are reported against
        (default: each axis's first value).
    compare : list of str or None
        The axes compared as choices in ``summary.md`` (default: ``base`` and the
        ``stages.*`` / ``backends.*`` / ``pipeline`` axes; the others are cases).
    keep_outputs : bool
        Keep each cell's ``field.npz`` and ``report.json`` in ``DIR/cells/<fingerprint>/``.
    missing_files : {"error", "skip"}
        A cell whose mesh or keyframe file is absent: an error, or skipped with a note
        (studies that include the shared meshes where they exist).
    """

    version: Literal[1] = 1
    name: str | None = None
    description: str | None = None
    base: str | dict[str, Any] | None = None
    axes: dict[str, list[Any] | AxisValues] = Field(default_factory=dict)
    zip: list[Annotated[list[str], Field(min_length=2)]] = Field(default_factory=list)
    exclude: list[dict[str, Any]] = Field(default_factory=list)
    seeds: int | list[int] | None = None
    repeats: Annotated[int, Field(ge=1, le=MAX_REPEATS)] = 3
    warmup: Literal["mesh", "cell", "none"] = "mesh"
    cache_meshes: Annotated[int, Field(ge=0)] = 4
    timeout_s: Annotated[float, Field(gt=0, le=1e7)] | None = None  # a timeout select() takes
    reference: dict[str, Any] = Field(default_factory=dict)
    compare: list[str] | None = None
    keep_outputs: bool = False
    missing_files: Literal["error", "skip"] = "error"

    @field_validator("seeds")
    @classmethod
    def _seed_count(cls, v: int | list[int] | None) -> int | list[int] | None:
        if isinstance(v, int) and not 1 <= v <= MAX_CELLS:
            raise ValueError(f"seeds must be between 1 and {MAX_CELLS:,} (one cell each), "
                             f"got {v:,}")
        return v

    @model_validator(mode="before")
    @classmethod
    def _axes_lists(cls, data: Any) -> Any:
        # an axis given as a bare scalar is a one-value axis; keep lists and mappings
        if isinstance(data, dict) and isinstance(data.get("axes"), dict):
            axes = {}
            for k, v in data["axes"].items():
                axes[k] = v if isinstance(v, (list, dict)) else [v]
            data = {**data, "axes": axes}
        return data

    @model_validator(mode="after")
    def _empty_axes(self) -> StudyModel:
        for key, v in self.axes.items():
            if isinstance(v, list) and not v:
                raise ValueError(f"axis '{key}' has no values")
        return self

    def axis_values(self, key: str) -> tuple[list[Any], list[str] | None]:
        """``(values, labels)`` of an axis (labels ``None`` when not given)."""
        v = self.axes[key]
        if isinstance(v, AxisValues):
            return list(v.values), list(v.labels) if v.labels is not None else None
        return list(v), None

    def select(self, wanted: dict[str, list[Any]]) -> StudyModel:
        """A copy keeping, per axis of ``wanted``, only the values (or labels) listed;
        the axes zipped with it keep the same positions (a ``reference`` left out falls
        back to the first value kept).

        Raises
        ------
        ValueError
            An unknown axis, or a value it does not have.
        """
        axes = dict(self.axes)
        reference = dict(self.reference)
        for key, keep in wanted.items():
            if key not in axes:
                raise ValueError(f"'{key}' is not an axis of this study")
            values, labels = self.axis_values(key)
            names = labels or [str(v) for v in values]
            idx = []
            for w in keep:
                hits = [i for i, (v, n) in enumerate(zip(values, names, strict=True))
                        if w == n or w == v]
                if not hits:
                    raise ValueError(f"{w!r} is not a value of axis '{key}'")
                idx.append(hits[0])
            if key in reference and reference[key] not in keep:
                del reference[key]  # the reference is gone: the first kept value is it
            group = next((g for g in self.zip if key in g), [key])
            for k in group:
                vals, labs = self.axis_values(k)
                axes[k] = AxisValues(values=[vals[i] for i in idx],
                                     labels=None if labs is None else [labs[i] for i in idx])
        return self.model_copy(update={"axes": axes, "reference": reference})


#: The top-level keys of a study file (``polarinterp validate`` tells studies by them).
STUDY_KEYS = frozenset(StudyModel.model_fields)
