"""polarinterp: topology-aware interpolation of N-RoSy fields on triangle meshes.

Implements Solomon & Vaxman, "Optimal Transport-Based Polar Interpolation of
Directional Fields" (ACM TOG 38(4), 2019).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = ["__version__", "hookimpl"]

if TYPE_CHECKING:
    from polarinterp.hookspecs import hookimpl


def __getattr__(name: str) -> Any:
    # Lazy so that ``import polarinterp`` stays cheap: ``from polarinterp import
    # hookimpl`` imports pluggy only when a plugin asks for it.
    if name == "hookimpl":
        from polarinterp.hookspecs import hookimpl

        return hookimpl
    raise AttributeError(f"module 'polarinterp' has no attribute {name!r}")
