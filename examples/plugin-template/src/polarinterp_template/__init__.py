"""A polarinterp plugin: a matcher stage and an lp backend named 'template'."""

from __future__ import annotations

__version__ = "0.1.0"
