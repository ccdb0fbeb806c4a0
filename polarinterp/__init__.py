"""polarinterp: topology-aware interpolation of N-RoSy fields on triangle meshes.

Implements Solomon & Vaxman, "Optimal Transport-Based Polar Interpolation of
Directional Fields" (ACM TOG 38(4), 2019).
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
