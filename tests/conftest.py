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
