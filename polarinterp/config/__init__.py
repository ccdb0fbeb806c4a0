"""Run configs: YAML → validated models → resolved against the plugin registry.

>>> from polarinterp.config import load_config, resolve        # doctest: +SKIP
>>> resolved = resolve(load_config("configs/example.yaml"))     # doctest: +SKIP
>>> resolved.stages["matcher"].backend.name                     # doctest: +SKIP

See ``docs/configs.md``.
"""

from __future__ import annotations

from polarinterp.config.errors import ConfigIssue, ConfigValidationError
from polarinterp.config.load import (
    ProviderInfo,
    ResolvedBackend,
    ResolvedConfig,
    ResolvedKeyframe,
    ResolvedMesh,
    ResolvedStage,
    build_backends,
    build_mesh,
    build_stages,
    config_source,
    load_config,
    load_resolved,
    parse_config,
    resolve,
    validate_files,
)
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
    "ResolvedConfig",
    "ResolvedKeyframe",
    "ResolvedMesh",
    "ResolvedStage",
    "RunConfig",
    "SingularitySpec",
    "SmoothestDesign",
    "StageChoice",
    "StagesConfig",
    "build_backends",
    "build_mesh",
    "build_stages",
    "config_source",
    "load_config",
    "load_resolved",
    "parse_config",
    "resolve",
    "validate_files",
]
