"""What the runner reports while it works (a rich display in the CLI, nothing by default)."""

from __future__ import annotations

from typing import Protocol

__all__ = ["NullProgress", "Progress"]


class Progress(Protocol):
    """Progress callbacks of a run."""

    def start(self, total_stage_calls: int, n_frames: int) -> None:
        """Called once the run's size is known."""

    def stage(self, stage: str, name: str, segment: int) -> None:
        """A stage call is about to start."""

    def stage_done(self, stage: str, name: str, segment: int, seconds: float) -> None:
        """A stage call finished."""

    def frame(self, what: str, k: int, total: int) -> None:
        """Per-frame work (``what``: "metrics", "baseline", "writing") reached frame ``k``."""

    def message(self, text: str) -> None:
        """A setup step (mesh, keyframes, backends)."""


class NullProgress:
    """A :class:`Progress` that shows nothing."""

    def start(self, total_stage_calls: int, n_frames: int) -> None:
        """Nothing."""

    def stage(self, stage: str, name: str, segment: int) -> None:
        """Nothing."""

    def stage_done(self, stage: str, name: str, segment: int, seconds: float) -> None:
        """Nothing."""

    def frame(self, what: str, k: int, total: int) -> None:
        """Nothing."""

    def message(self, text: str) -> None:
        """Nothing."""
