"""Small study files on built-in meshes for the study tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

#: Eight +1/4 singularities at icosahedron vertices (valid on every icosphere) → smoothest.
SPHERE_KEYS = [
    {"design": {"method": "prescribed",
                "singularities": [{"vertex": v, "index": 1} for v in range(8)]}},
    {"design": {"method": "smoothest", "constraints": [{"face": 0, "angle": 0.0}]}},
]
#: A ±1/4 pair on the 12 × 12 torus → smoothest.
TORUS_KEYS = [
    {"design": {"method": "prescribed",
                "singularities": [{"vertex": 0, "index": 1}, {"vertex": 40, "index": -1}]}},
    {"design": {"method": "smoothest"}},
]


def base_config(**over: Any) -> dict[str, Any]:
    """A run config on ``icosphere:1`` with N = 4 and 3 frames."""
    cfg: dict[str, Any] = {
        "mesh": "icosphere:1",
        "N": 4,
        "frames": 3,
        "keyframes": SPHERE_KEYS,
        "backends": {"poisson": "scipy-direct", "lp": "highs-lp", "geodesic": "heat"},
    }
    cfg.update(over)
    return cfg


def write_study(directory: Path, name: str = "study.yaml", **study: Any) -> Path:
    """Write a study file (``base`` defaults to :func:`base_config`)."""
    data = {"base": base_config(), "repeats": 1, **study}
    path = directory / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path
