"""Wall-time accounting of a run: everything ``report.json`` ``timings`` itemises.

:class:`Clock` accumulates seconds under dotted keys (``runner.connection``,
``output.field.npz`` …) around the runner's own work; the stages are timed by the plugin
manager (:meth:`~polarinterp.registry.PolarInterpPluginManager.call_stage`) and the setup
steps by :func:`polarinterp.run.run_config`. :func:`process_age` is how long the process
had been running when asked (the CLI's start-up before a run: interpreter and imports).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator

__all__ = ["Clock", "process_age"]


class Clock:
    """Seconds accumulated per key; ``with clock("runner.crossings"): …``.

    Nested use of *different* keys counts the inner time under both: keep the keys of
    one clock disjoint in time (the runner does), so that they sum to wall time.
    """

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextlib.contextmanager
    def __call__(self, key: str) -> Iterator[None]:
        t = time.perf_counter()
        try:
            yield
        finally:
            self.add(key, time.perf_counter() - t)

    def add(self, key: str, seconds: float) -> None:
        """Add ``seconds`` to ``key``."""
        self.seconds[key] = self.seconds.get(key, 0.0) + float(seconds)

    def group(self, prefix: str) -> dict[str, float]:
        """``{rest: seconds}`` of the keys ``prefix.rest``."""
        p = prefix + "."
        return {k[len(p) :]: v for k, v in self.seconds.items() if k.startswith(p)}


def process_age() -> float | None:
    """Seconds since this process started (Linux ``/proc``; else ``psutil``; else ``None``)."""
    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
        start = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22: starttime
        return max(uptime - start, 0.0)
    except (OSError, ValueError, IndexError):
        pass
    try:
        import psutil  # type: ignore[import-not-found]
    except ImportError:
        return None
    return max(time.time() - psutil.Process().create_time(), 0.0)
