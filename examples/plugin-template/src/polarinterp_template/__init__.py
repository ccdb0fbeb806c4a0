"""Template polarinterp plugin: an lp backend and a matcher stage."""

from __future__ import annotations

__version__ = "0.1.0"
