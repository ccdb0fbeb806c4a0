"""Shared fixtures. Tests that need ``../shared/meshes`` skip with a reason when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_meshes_dir() -> Path | None:
    """``$POLARINTERP_SHARED/meshes`` or ``<repo>/../shared/meshes``, if it exists."""
    root = os.environ.get("POLARINTERP_SHARED")
    path = Path(root) / "meshes" if root else REPO.parent / "shared" / "meshes"
    return path if path.is_dir() else None


SHARED = shared_meshes_dir()
SKIP_NO_SHARED = "../shared/meshes is absent (set POLARINTERP_SHARED to the shared/ folder)"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared meshes folder; skips the test when it is absent."""
    if SHARED is None:
        pytest.skip(SKIP_NO_SHARED)
    return SHARED


def shared_file(name: str) -> Path:
    """Path of one shared file; skips the calling test when it is absent."""
    if SHARED is None or not (SHARED / name).exists():
        pytest.skip(f"{name}: {SKIP_NO_SHARED}")
    return SHARED / name


def config_missing_shared(path: Path) -> Path | None:
    """The first ``../shared`` file a config refers to that is absent, else ``None``.

    Configs on the shared meshes (``../../shared/meshes`` relative to ``configs/``)
    can only be validated or run where that folder exists.
    """
    from polarinterp.config import load_config

    cfg = load_config(path)
    files = [cfg.mesh.path] + [getattr(k, a) for k in cfg.keyframes for a in ("rawfield", "npz")]
    for f in files:
        if f is not None and not Path(f).is_file() and "shared" in str(f):
            return Path(f)
    return None


def skip_if_config_needs_shared(path: Path) -> None:
    """Skip the calling test when the config needs an absent shared file."""
    missing = config_missing_shared(path)
    if missing is not None:
        pytest.skip(f"{path.name}: {missing} is absent ({SKIP_NO_SHARED})")


def backend_params(classes) -> list:
    """``pytest.param`` per backend class, skipped with its reason when unavailable.

    Used to parametrise fixtures over every backend of a kind (POT style), so each test
    runs on all of them.
    """
    return [
        pytest.param(
            b,
            id=b.name,
            marks=pytest.mark.skipif(not b.available(), reason=b.unavailable_message()),
        )
        for b in classes
    ]
