"""The resolved form of a run config: fully explicit, plain data, reproducible.

:func:`polarinterp.config.resolve` produces a :class:`ResolvedConfig`; its
``model_dump(mode="json")`` is what ``report.json`` records and what reproduces the run
(:meth:`ResolvedConfig.to_run_config`; :meth:`ResolvedConfig.fingerprint` keys caches and
studies). :class:`ResolvedChoices` is its stage-and-backend part.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from polarinterp import __version__
from polarinterp.config.models import (
    SCHEMA_VERSION,
    BackendChoice,
    BackendsConfig,
    KeyframeSpec,
    MeshSpec,
    OutputConfig,
    RunConfig,
    StageChoice,
    StagesConfig,
)
from polarinterp.records import Provider

__all__ = [
    "ProviderInfo",
    "ResolvedBackend",
    "ResolvedChoices",
    "ResolvedConfig",
    "ResolvedKeyframe",
    "ResolvedMesh",
    "ResolvedStage",
]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ProviderInfo(_Frozen):
    """Plain-data :class:`~polarinterp.records.Provider`."""

    plugin: str
    distribution: str | None = None
    version: str | None = None
    entry_point: str | None = None
    builtin: bool = False

    @classmethod
    def of(cls, provider: Provider | None) -> ProviderInfo:
        """From a record's provider (``plugin="?"`` when unknown)."""
        if provider is None:
            return cls(plugin="?")
        return cls(**provider.as_dict())


class ResolvedBackend(_Frozen):
    """A backend choice with every option filled in.

    Attributes
    ----------
    kind, name : str
    options : dict
        ``options_model(...).model_dump(mode="json")``: every field explicit.
    capabilities : list of str
    provider : ProviderInfo
    """

    kind: str
    name: str
    options: dict[str, Any]
    capabilities: list[str]
    provider: ProviderInfo


class ResolvedStage(_Frozen):
    """A stage choice with every option filled in.

    Attributes
    ----------
    stage, name : str
    options : dict
        Every field of the implementation's options model, explicit.
    backend : ResolvedBackend or None
        Its ``backend_kind`` backend (per stage; may differ from the run-wide one).
    uses : list of str
        Further backend kinds, taken from :attr:`ResolvedConfig.backends`.
    provider : ProviderInfo
    """

    stage: str
    name: str
    options: dict[str, Any]
    backend: ResolvedBackend | None
    uses: list[str]
    provider: ProviderInfo


class ResolvedMesh(_Frozen):
    """``path`` (absolute) or built-in ``name`` with explicit ``options``."""

    path: str | None = None
    name: str | None = None
    options: dict[str, Any] = Field(default_factory=dict)
    provider: ProviderInfo | None = None


class ResolvedKeyframe(_Frozen):
    """A keyframe with its time filled in and its path absolute.

    Attributes
    ----------
    t : float
    frame_index : int
        ``round(t * frames)``: the output frame equal to this keyframe.
    source : {"rawfield", "npz", "design"}
    rawfield, npz : str or None
    frame : int or None
        For ``npz``: which frame of ``vectors`` (``-1`` = last).
    design : dict or None
        The design spec with every default filled in.
    """

    t: float
    frame_index: int
    source: Literal["rawfield", "npz", "design"]
    rawfield: str | None = None
    npz: str | None = None
    frame: int | None = None
    design: dict[str, Any] | None = None


class ResolvedChoices(_Frozen):
    """Every stage and backend choice, explicit: the part of a run a config's ``stages:``,
    ``backends:`` and ``plugins:`` resolve to (also what the Python API resolves).

    Attributes
    ----------
    stages : dict of str to ResolvedStage
        Every stage kind that has an implementation (pipeline order).
    missing_stages : list of str
        Stage kinds with no registered implementation (not named in the config).
    backends : dict of str to ResolvedBackend
        Run-wide backend per kind (every kind with an available backend).
    plugins : list of ProviderInfo
        Every provider of something chosen, deduplicated.
    """

    stages: dict[str, ResolvedStage]
    missing_stages: list[str]
    backends: dict[str, ResolvedBackend]
    plugins: list[ProviderInfo]

    def stage_backends(self, stage: str) -> dict[str, ResolvedBackend]:
        """Backends a stage is built with: its own ``backend`` plus its ``uses`` kinds."""
        s = self.stages[stage]
        out: dict[str, ResolvedBackend] = {}
        if s.backend is not None:
            out[s.backend.kind] = s.backend
        for kind in s.uses:
            if kind not in out:
                out[kind] = self.backends[kind]
        return out


class ResolvedConfig(_Frozen):
    """A fully explicit run description; ``model_dump(mode="json")`` reproduces it.

    Attributes
    ----------
    version : int
    polarinterp_version : str
    source : str or None
        The config file it came from.
    pipeline : str
    mesh : ResolvedMesh
    N, frames, seed : int
    keyframes : list of ResolvedKeyframe
    stages : dict of str to ResolvedStage
        Every stage kind that has an implementation (pipeline order).
    missing_stages : list of str
        Stage kinds with no registered implementation (not named in the config).
    backends : dict of str to ResolvedBackend
        Run-wide backend per kind (every kind with an available backend).
    plugins : list of ProviderInfo
        Every provider of something chosen, deduplicated.
    output : OutputConfig
    """

    version: int = SCHEMA_VERSION
    polarinterp_version: str = __version__
    source: str | None = None
    pipeline: str
    mesh: ResolvedMesh
    N: int
    frames: int
    seed: int
    keyframes: list[ResolvedKeyframe]
    stages: dict[str, ResolvedStage]
    missing_stages: list[str]
    backends: dict[str, ResolvedBackend]
    plugins: list[ProviderInfo]
    output: OutputConfig

    @property
    def choices(self) -> ResolvedChoices:
        """The stage and backend choices alone (what :func:`polarinterp.run.assembly` needs)."""
        return ResolvedChoices(
            stages=self.stages,
            missing_stages=self.missing_stages,
            backends=self.backends,
            plugins=self.plugins,
        )

    def stage_backends(self, stage: str) -> dict[str, ResolvedBackend]:
        """Backends a stage is built with (:meth:`ResolvedChoices.stage_backends`)."""
        return self.choices.stage_backends(stage)

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of everything but ``source``.

        Equal fingerprints mean the same run (same inputs, choices, options and
        provider versions): a key for caches and studies.
        """
        import hashlib
        import json

        data = self.model_dump(mode="json", exclude={"source"})
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def to_run_config(self) -> RunConfig:
        """The equivalent :class:`RunConfig` with everything explicit.

        ``resolve(resolved.to_run_config(), pm)`` gives back an equal config (up to
        ``source``) on the same installation.
        """
        third_party = sorted(
            {p.distribution or p.plugin for p in self.plugins if not p.builtin}
        )
        mesh = (
            MeshSpec(path=Path(self.mesh.path)) if self.mesh.path
            else MeshSpec(name=self.mesh.name, options=dict(self.mesh.options))
        )
        keyframes = []
        for k in self.keyframes:
            data: dict[str, Any] = {"t": k.t}
            if k.rawfield:
                data["rawfield"] = k.rawfield
            elif k.npz:
                data["npz"] = k.npz
                data["frame"] = k.frame
            else:
                data["design"] = k.design
            keyframes.append(KeyframeSpec.model_validate(data))
        stages = StagesConfig(**{
            name: StageChoice(
                name=s.name,
                backend=s.backend.name if s.backend else None,
                backend_options=dict(s.backend.options) if s.backend else {},
                options=dict(s.options),
            )
            for name, s in self.stages.items()
        })
        backends = BackendsConfig(**{
            kind: BackendChoice(name=b.name, options=dict(b.options))
            for kind, b in self.backends.items()
        })
        return RunConfig(
            version=self.version,  # type: ignore[arg-type]
            pipeline=self.pipeline,  # type: ignore[arg-type]
            mesh=mesh,
            N=self.N,
            frames=self.frames,
            keyframes=keyframes,
            stages=stages,
            backends=backends,
            plugins=third_party,
            seed=self.seed,
            output=self.output,
        )
