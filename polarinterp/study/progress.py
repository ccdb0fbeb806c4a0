"""Progress of a study over its cells: a no-op default and a rich bar (running / done /
failed, ETA), with one line per failed cell above it."""

from __future__ import annotations

from typing import Any

__all__ = ["NullStudyProgress", "RichStudyProgress", "StudyProgress"]


class StudyProgress:
    """What the driver reports; every method may be a no-op."""

    def start(self, total: int, workers: int, done_before: int) -> None:
        """``total`` cells to run now on ``workers``; ``done_before`` skipped (done)."""

    def running(self, n: int) -> None:
        """``n`` cells are running."""

    def finished(self, cell: Any, status: str, message: str | None = None) -> None:
        """One cell finished (``ok``, ``error`` or ``timeout``)."""

    def message(self, text: str) -> None:
        """A note (set-up steps, warnings)."""

    def stop(self) -> None:
        """The study ended (or was interrupted)."""


NullStudyProgress = StudyProgress


class RichStudyProgress(StudyProgress):
    """A ``rich`` progress bar on stderr."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.console = Console(stderr=True)
        self.bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("running {task.fields[running]} · failed {task.fields[failed]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=self.console,
        )
        self.task: Any = None
        self.failed = 0

    def start(self, total: int, workers: int, done_before: int) -> None:
        """Start the bar."""
        self.bar.start()
        note = f" ({done_before} done before)" if done_before else ""
        self.task = self.bar.add_task(f"cells on {workers} worker(s){note}", total=total,
                                      running=0, failed=0)

    def running(self, n: int) -> None:
        """Update the running count."""
        if self.task is not None:
            self.bar.update(self.task, running=n)

    def finished(self, cell: Any, status: str, message: str | None = None) -> None:
        """Advance; print failed cells."""
        if status != "ok":
            self.failed += 1
            self.console.print(f"cell {cell.index} ({cell.label()}): {status}"
                               + (f" — {message}" if message else ""), highlight=False)
        if self.task is not None:
            self.bar.update(self.task, advance=1, failed=self.failed)

    def message(self, text: str) -> None:
        """Print a note."""
        self.console.print(text, highlight=False)

    def stop(self) -> None:
        """Stop the bar."""
        self.bar.stop()
