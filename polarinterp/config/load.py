"""Read a YAML run config and validate its structure (:class:`RunConfig`).

:func:`load_config` parses a file, :func:`parse_config` an already-parsed mapping; names
of stages, backends and meshes are checked later, by :func:`polarinterp.config.resolve`.
Relative paths inside a config are resolved against its directory. Every problem is
reported in one :class:`~polarinterp.config.errors.ConfigValidationError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from polarinterp.config.errors import (
    ConfigIssue,
    ConfigValidationError,
    issues_from_validation_error,
)
from polarinterp.config.models import RunConfig

__all__ = ["config_source", "load_config", "parse_config"]


def _label(path: Path | str) -> str:
    return str(path)


def load_config(path: str | Path) -> RunConfig:
    """Read and validate a YAML run config (structure only; see :func:`resolve`).

    Relative paths inside it are resolved against its directory.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    RunConfig
        With the file remembered for error messages (``config_source(cfg)``).

    Raises
    ------
    ConfigValidationError
        File missing, invalid YAML, or every schema problem (one issue each).
    """
    from polarinterp.config.yaml_io import load_yaml_file

    path = Path(path)
    label = _label(path)
    data = load_yaml_file(path)  # regular file, size, UTF-8, strict YAML (duplicate keys)
    return parse_config(data, source=label, base_dir=path.resolve().parent)


def parse_config(
    data: Any, *, source: str | None = None, base_dir: str | Path | None = None
) -> RunConfig:
    """Validate an already-parsed mapping as a :class:`RunConfig`.

    Parameters
    ----------
    data : mapping
        E.g. from ``yaml.safe_load``.
    source : str, optional
        Name for error messages.
    base_dir : path, optional
        Directory relative paths are resolved against (default: unchanged).

    Raises
    ------
    ConfigValidationError
    """
    if data is None:
        raise ConfigValidationError([ConfigIssue(source, "", "config is empty")])
    if not isinstance(data, Mapping):
        raise ConfigValidationError(
            [ConfigIssue(source, "", f"top level must be a mapping, not {type(data).__name__}")]
        )
    if "axes" in data and "keyframes" not in data:  # a study file given to run/validate
        raise ConfigValidationError([ConfigIssue(
            source, "", "this is a study file (it has 'axes'), not a run config: run it with "
            "'polarinterp study FILE -o DIR'")])  # fmt: skip
    context = {"base_dir": Path(base_dir)} if base_dir is not None else None
    try:
        cfg = RunConfig.model_validate(dict(data), context=context)
    except ValidationError as err:
        raise ConfigValidationError(
            issues_from_validation_error(err, file=source, model=RunConfig)
        ) from None
    cfg._source = source
    return cfg


def config_source(config: RunConfig) -> str | None:
    """The file a config was loaded from (``None`` if built in memory)."""
    return config._source
