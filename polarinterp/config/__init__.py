"""Run configs: YAML → validated models → resolved against the plugin registry.

==============  ==================================================================
module          what it holds
==============  ==================================================================
``models``      the schema (:class:`RunConfig`, pydantic, unknown keys forbidden)
``load``        :func:`load_config` / :func:`parse_config` (YAML → :class:`RunConfig`)
``resolve``     :func:`resolve` / :func:`resolve_choices` (names, options, defaults)
``resolved``    :class:`ResolvedConfig` / :class:`ResolvedChoices` (explicit, plain data)
``errors``      :class:`ConfigIssue`, :class:`ConfigValidationError` (all issues at once)
==============  ==================================================================

>>> from polarinterp.config import load_config, resolve        # doctest: +SKIP
>>> resolved = resolve(load_config("configs/example.yaml"))     # doctest: +SKIP
>>> resolved.stages["matcher"].backend.name                     # doctest: +SKIP

See ``docs/configs.md``.
"""

from __future__ import annotations

from polarinterp.config.errors import ConfigIssue, ConfigValidationError
from polarinterp.config.load import config_source, load_config, parse_config
from polarinterp.config.models import (
    SCHEMA_VERSION,
    BackendChoice,
    BackendsConfig,
    ConstraintSpec,
    KeyframeSpec,
    MeshSpec,
    OutputConfig,
    PrescribedDesign,
    RunConfig,
    SingularitySpec,
    SmoothestDesign,
    StageChoice,
    StagesConfig,
)
from polarinterp.config.resolve import load_resolved, resolve, resolve_choices, validate_files
from polarinterp.config.resolved import (
    ProviderInfo,
    ResolvedBackend,
    ResolvedChoices,
    ResolvedConfig,
    ResolvedKeyframe,
    ResolvedMesh,
    ResolvedStage,
)

__all__ = [
    "SCHEMA_VERSION",
    "BackendChoice",
    "BackendsConfig",
    "ConfigIssue",
    "ConfigValidationError",
    "ConstraintSpec",
    "KeyframeSpec",
    "MeshSpec",
    "OutputConfig",
    "PrescribedDesign",
    "ProviderInfo",
    "ResolvedBackend",
    "ResolvedChoices",
    "ResolvedConfig",
    "ResolvedKeyframe",
    "ResolvedMesh",
    "ResolvedStage",
    "RunConfig",
    "SingularitySpec",
    "SmoothestDesign",
    "StageChoice",
    "StagesConfig",
    "config_source",
    "load_config",
    "load_resolved",
    "parse_config",
    "resolve",
    "resolve_choices",
    "validate_files",
]
