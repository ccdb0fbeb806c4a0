"""Run-config schema (one concept): YAML → pydantic models, unknown keys forbidden.

Structure only: names of stages, backends and built-in meshes, and every
``options`` mapping, are checked against the registry by
:func:`polarinterp.config.resolve`, which validates each ``options`` against
the chosen implementation's own options model. ``docs/configs.md`` documents the
schema; ``polarinterp schema`` prints it as JSON Schema.

File paths may name environment variables (``${POLARINTERP_SHARED:-../../shared}/…``:
:mod:`polarinterp.config.envvars`). Relative paths are resolved against the config
file's directory (pass ``context={"base_dir": …}`` to ``model_validate``;
:func:`load_config` does).

Types are **strict** (pydantic strict mode): YAML ``true`` is not the integer 1, ``'4'``
is not the integer 4 and ``4.0`` is not an integer; an integer is accepted where a float
is expected. Paths are strings. Numbers have ranges: ``N`` in [1, 64], ``frames >= 1``,
``seed`` in [0, 2**63 - 1], index numerators within ``|I| <= 2**31 - 1`` (a singularity's
nonzero), angles finite with ``|angle| <= 1e6`` rad, constraint vectors finite
(:mod:`polarinterp.limits` holds the shared rules).
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from polarinterp.config.envvars import expand_vars
from polarinterp.limits import (
    MAX_ANGLE,
    MAX_FRAMES,
    MAX_INDEX,
    MAX_SEED,
    shown,
    singularity_index_problem,
)

__all__ = [
    "SCHEMA_VERSION",
    "BackendChoice",
    "BackendsConfig",
    "ConstraintSpec",
    "DesignSpec",
    "KeyframeSpec",
    "MeshSpec",
    "OutputConfig",
    "PrescribedDesign",
    "RunConfig",
    "SingularitySpec",
    "SmoothestDesign",
    "StageChoice",
    "StagesConfig",
]

#: Version of this schema (the ``version:`` key).
SCHEMA_VERSION = 1



class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


#: A path given as a YAML string (strict mode would refuse ``str`` for ``Path``).
PathStr = Annotated[Path, Field(strict=False)]
#: An index numerator (boundary loop, generator); a singularity's uses ``_nonzero`` too.
Numerator = Annotated[int, Field(ge=-MAX_INDEX, le=MAX_INDEX)]
#: An angle in radians.
Angle = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_ANGLE, le=MAX_ANGLE)]


def _finite_vector(v: list[float]) -> list[float]:
    import math

    if not all(math.isfinite(x) and abs(x) <= 1e100 for x in v):
        raise ValueError("vector components must be finite numbers with |x| <= 1e100")
    return v


def _resolve_path(value: Any, info: ValidationInfo) -> Any:
    if value is None:
        return None
    path = Path(expand_vars(str(value))).expanduser()
    base = (info.context or {}).get("base_dir") if info.context else None
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    return path


class BackendChoice(_Strict):
    """A backend choice: ``lp: highs-milp`` or ``lp: {name: highs-milp, options: {...}}``.

    Attributes
    ----------
    name : str or None
        Backend name; ``None`` picks the default of the kind.
    options : dict
        Validated against the chosen backend's options model.
    """

    name: str | None = None
    options: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data: Any) -> Any:
        return {"name": data} if isinstance(data, str) else data


class BackendsConfig(_Strict):
    """Run-wide backend per kind (stages may override their own ``backend``)."""

    poisson: BackendChoice | None = None
    lp: BackendChoice | None = None
    sdp: BackendChoice | None = None
    geodesic: BackendChoice | None = None

    def choice(self, kind: str) -> BackendChoice | None:
        """The choice for ``kind`` (``None`` when not given)."""
        return getattr(self, kind)


class StageChoice(_Strict):
    """A stage choice: ``matcher: lp`` or a mapping.

    Attributes
    ----------
    name : str or None
        Implementation name; ``None`` picks the default.
    backend : str or None
        Backend (of the implementation's ``backend_kind``); ``None``: the run-wide
        ``backends.<kind>``, else the default having the required capabilities.
    backend_options : dict
        Options of that backend.
    options : dict
        Validated against the implementation's options model.
    """

    name: str | None = None
    backend: str | None = None
    backend_options: dict[str, Any] = Field(default_factory=dict)
    options: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data: Any) -> Any:
        return {"name": data} if isinstance(data, str) else data


class StagesConfig(_Strict):
    """One optional :class:`StageChoice` per stage kind (keys = ``STAGE_KINDS``)."""

    preprocessor: StageChoice | None = None
    matcher: StageChoice | None = None
    splatter: StageChoice | None = None
    boundary_optimizer: StageChoice | None = None
    generator_solver: StageChoice | None = None
    detail_interpolator: StageChoice | None = None
    reconstructor: StageChoice | None = None
    synchronizer: StageChoice | None = None
    magnitude_interpolator: StageChoice | None = None

    def choice(self, stage: str) -> StageChoice | None:
        """The choice for ``stage`` (``None`` when not given)."""
        return getattr(self, stage)


class MeshSpec(_Strict):
    """The mesh: a file (``path``) or a built-in mesh (``name`` + ``options``).

    A bare string is a path when it contains ``/`` or has a file suffix
    (``mesh.obj``), else a built-in name (``icosphere``, ``icosphere:3``). Supported
    file formats are checked when the config is resolved.
    """

    path: PathStr | None = None
    name: str | None = None
    options: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data: Any) -> Any:
        if isinstance(data, str):
            # decided on what ${MESH} holds; an unset variable is left to the file check,
            # which names it
            seen = expand_vars(data)
            if "/" in seen or "\\" in seen or Path(seen).suffix or "${" in seen:
                return {"path": data}
            return {"name": seen}
        return data

    _abs = field_validator("path", mode="after")(_resolve_path)

    @model_validator(mode="after")
    def _one(self) -> MeshSpec:
        if (self.path is None) == (self.name is None):
            raise ValueError("give exactly one of 'path' (a mesh file) or 'name' (built-in)")
        if self.path is not None and self.options:
            raise ValueError("'options' applies to built-in meshes only, not to 'path'")
        return self


class SingularitySpec(_Strict):
    """A prescribed singular vertex: index ``index / N`` at ``vertex``."""

    vertex: Annotated[int, Field(ge=0)]
    index: int

    @field_validator("index")
    @classmethod
    def _nonzero(cls, v: int) -> int:
        why = singularity_index_problem(v)  # the rule design --singularity follows too
        if why is not None:
            raise ValueError(why)
        return v


class ConstraintSpec(_Strict):
    """A hard direction constraint on one face: ``angle`` or ``vector``, not both.

    Attributes
    ----------
    face : int
    angle : float or None
        Radians in the face basis (``B1 = normalize(x1 - x0)``, ``B2 = n × B1``), as
        :func:`polarinterp.field.design.design_smoothest` takes it.
    vector : list of 3 floats or None
        A 3-D direction; the pipeline projects it into the face's tangent plane.
    """

    face: Annotated[int, Field(ge=0)]
    angle: Angle | None = None
    vector: (
        Annotated[list[float], Field(min_length=3, max_length=3), AfterValidator(_finite_vector)]
        | None
    ) = None

    @model_validator(mode="after")
    def _one(self) -> ConstraintSpec:
        if (self.angle is None) == (self.vector is None):
            raise ValueError("give exactly one of 'angle' or 'vector'")
        return self


class PrescribedDesign(_Strict):
    """Design by prescribed indices (:func:`polarinterp.field.design.design_from_indices`).

    Attributes
    ----------
    singularities : list of SingularitySpec
        Interior vertices and index numerators (index = numerator / N).
    boundary_indices, generator_indices : dict of int to int, list of int, or None
        Per loop / generator cycle; entries not given are chosen by the designer
        (smoothest admissible integers).
    theta0 : float
        Angle of the field in the mesh's reference face (radians).
    verify : bool
        Recompute the indices from the designed field and fail if they differ.
    legalize : bool
        Correct the design where an edge would rotate by ``≥ π/N`` (the smallest
        change; :mod:`polarinterp.field.realisable`). ``false``: the plain trivial
        connection, refused where principal matching would see other indices.
    margin : float
        Corrected edges end at ``≤ (1 − margin) π/N``; ``0 < margin < 1``.
    """

    method: Literal["prescribed"]
    singularities: list[SingularitySpec] = Field(default_factory=list)
    boundary_indices: dict[int, Numerator] | list[Numerator] | None = None
    generator_indices: dict[int, Numerator] | list[Numerator] | None = None
    theta0: Angle = 0.0
    verify: bool = True
    legalize: bool = True
    margin: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.05

    @field_validator("boundary_indices", "generator_indices", mode="before")
    @classmethod
    def _integer_keys(cls, v: Any) -> Any:
        """Keys written as decimal strings (a resolved config read back from JSON, whose
        object keys are strings) are the loop / cycle ids they spell."""
        if isinstance(v, dict):
            out: dict[Any, Any] = {}
            for k, x in v.items():
                key = int(k) if isinstance(k, str) and k.isascii() and k.isdecimal() else k
                if key in out:  # {0: -1, "0": 2}: one id written twice
                    raise ValueError(f"id {key} is given twice ({shown(k)} and another spelling)")
                out[key] = x
            return out
        return v

    @field_validator("singularities")
    @classmethod
    def _distinct(cls, v: list[SingularitySpec]) -> list[SingularitySpec]:
        seen: set[int] = set()
        for s in v:
            if s.vertex in seen:
                raise ValueError(f"vertex {s.vertex} is given twice")
            seen.add(s.vertex)
        return v


class SmoothestDesign(_Strict):
    """The smoothest field (Knöppel et al. 2013) with optional hard constraints
    (:func:`polarinterp.field.design.design_smoothest`; its random start uses the run's
    ``seed``)."""

    method: Literal["smoothest"]
    constraints: list[ConstraintSpec] = Field(default_factory=list)


DesignSpec = Annotated[PrescribedDesign | SmoothestDesign, Field(discriminator="method")]


class KeyframeSpec(_Strict):
    """One keyframe: exactly one of ``rawfield``, ``npz`` or ``design``.

    Attributes
    ----------
    t : float or None
        Time in [0, 1] (first 0, last 1); must fall on a frame (``t * frames`` an
        integer). ``None`` everywhere: evenly spaced, rounded to frames.
    rawfield : Path or None
        A Directional ``.rawfield`` file.
    npz : Path or None
        An ``.npz`` with ``vectors`` of shape (|F|, 3) or (frames, |F|, 3)
        (e.g. a previous run's ``field.npz``); ``frame`` picks one (default: last).
    frame : int or None
        Only with ``npz``.
    design : PrescribedDesign or SmoothestDesign or None
    """

    t: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    rawfield: PathStr | None = None
    npz: PathStr | None = None
    frame: int | None = None
    design: DesignSpec | None = None

    _abs = field_validator("rawfield", "npz", mode="after")(_resolve_path)

    @model_validator(mode="after")
    def _one_source(self) -> KeyframeSpec:
        given = [k for k in ("rawfield", "npz", "design") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of 'rawfield', 'npz' or 'design'"
                + (f" (got {', '.join(given)})" if given else "")
            )
        if self.frame is not None and self.npz is None:
            raise ValueError("'frame' applies to 'npz' keyframes only")
        return self

    @property
    def source(self) -> str:
        """``"rawfield"``, ``"npz"`` or ``"design"``."""
        return "rawfield" if self.rawfield else "npz" if self.npz else "design"


class OutputConfig(_Strict):
    """Output options of ``polarinterp run``.

    Attributes
    ----------
    rawfield : bool
        Also write ``frames/frame_NNNN.rawfield``.
    baseline : bool
        Compute the linear baseline's metrics for the report.
    baseline_frames : bool
        Also write ``baseline.npz``: the linear baseline's frames, laid out as
        ``field.npz`` (what ``polarinterp render --baseline`` draws).
    dtype : {"float64", "float32"}
        Of the stored ``vectors`` and ``magnitudes`` (``float32``: half the file; the
        values rounded once from the float64 computation).
    compress : bool
        Deflate the ``.npz`` entries (``numpy.savez_compressed``'s bytes). Off by default:
        unit vectors compress by ~5 % at ~10 MB/s, where a stored entry writes at disk
        speed (and can be memory-mapped frame by frame).
    """

    rawfield: bool = False
    baseline: bool = True
    baseline_frames: bool = False
    dtype: Literal["float64", "float32"] = "float64"
    compress: bool = False


class RunConfig(_Strict):
    """A run: mesh, N, frames, keyframes, stage and backend choices.

    Attributes
    ----------
    version : int
        Schema version (1).
    pipeline : {"polar", "linear"}
        ``linear`` is the baseline :math:`(1-t)w^0 + t w^1` on the power form.
    mesh : MeshSpec
    N : int
        Symmetry order, >= 1.
    frames : int
        ``n``: the output has ``n + 1`` frames.
    keyframes : list of KeyframeSpec
        At least two.
    stages : StagesConfig
    backends : BackendsConfig
    plugins : list of str
        Third-party plugins (entry-point or distribution names) this config needs;
        a missing or broken one is an error.
    seed : int
        Seed of every random choice (reproducibility), in ``[0, 2**63 - 1]``.
    output : OutputConfig
    """

    version: Literal[1] = SCHEMA_VERSION
    pipeline: Literal["polar", "linear"] = "polar"
    mesh: MeshSpec
    N: Annotated[int, Field(ge=1, le=64)]
    frames: Annotated[int, Field(ge=1, le=MAX_FRAMES)]
    keyframes: Annotated[list[KeyframeSpec], Field(min_length=2)]
    stages: StagesConfig = Field(default_factory=StagesConfig)
    backends: BackendsConfig = Field(default_factory=BackendsConfig)
    plugins: list[str] = Field(default_factory=list)
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] = 0
    output: OutputConfig = Field(default_factory=OutputConfig)

    #: The file it was loaded from, for error messages (not part of the schema).
    _source: str | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _times(self) -> RunConfig:
        from polarinterp.config.errors import KeyedValueError

        ts = [k.t for k in self.keyframes]
        given = [t is not None for t in ts]
        if any(given) and not all(given):
            missing = given.index(False)
            raise KeyedValueError(("keyframes", missing, "t"),
                                  "give 't' for every keyframe or for none")  # fmt: skip
        if all(given):
            times = [float(t) for t in ts if t is not None]
            last = len(times) - 1
            if times[0] != 0.0:
                raise KeyedValueError(
                    ("keyframes", 0, "t"), f"keyframe times must start at 0, got {times[0]}"
                )
            if times[-1] != 1.0:
                raise KeyedValueError(
                    ("keyframes", last, "t"), f"keyframe times must end at 1, got {times[-1]}"
                )
            for i, (a, b) in enumerate(pairwise(times)):
                if b <= a:
                    raise KeyedValueError(
                        ("keyframes", i + 1, "t"),
                        f"keyframe times must be strictly increasing ({b} after {a})",
                    )
            for i, t in enumerate(times):
                if abs(t * self.frames - round(t * self.frames)) > 1e-9:
                    raise KeyedValueError(
                        ("keyframes", i, "t"),
                        f"keyframe time {t} does not fall on a frame (t * frames must be an "
                        f"integer; frames = {self.frames})",
                    )
            frame_of = [round(t * self.frames) for t in times]
            for i in range(1, len(times)):
                if frame_of[i] <= frame_of[i - 1]:
                    raise KeyedValueError(
                        ("keyframes", i, "t"),
                        f"keyframe time {times[i]} falls on frame {frame_of[i]}, as keyframe "
                        f"{i - 1}'s time {times[i - 1]} does (frames = {self.frames}; each "
                        "keyframe needs a frame of its own)",
                    )
        elif len(self.keyframes) - 1 > self.frames:
            raise ValueError(
                f"{len(self.keyframes)} keyframes need at least {len(self.keyframes) - 1} frames"
            )
        return self

    def keyframe_times(self) -> list[float]:
        """Keyframe times, filled in (evenly spaced, rounded to frames, when not given)."""
        if self.keyframes[0].t is not None:
            return [float(k.t) for k in self.keyframes if k.t is not None]
        m = len(self.keyframes) - 1
        return [round(i * self.frames / m) / self.frames for i in range(m + 1)]

