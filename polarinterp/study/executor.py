"""The executor: a child process that runs cells, so a cell's time limit can be enforced.

A Dask task cannot be interrupted inside a worker, so each worker runs its cells in one
long-lived child process (``python -m polarinterp.study.executor``) started with the
BLAS/OpenMP thread counts pinned to 1 in its environment (``OMP_NUM_THREADS``,
``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``, ``VECLIB_MAXIMUM_THREADS``,
``NUMEXPR_NUM_THREADS``), set before it imports numpy. The child keeps its
:class:`~polarinterp.study.cell.CellRunner` — the mesh cache — between cells. When a
cell exceeds ``timeout_s`` the parent kills the child (SIGKILL) and records the cell as
``timeout``; the next cell starts a fresh child (its cache empty again). A child that
dies (out of memory, a crash in native code) is recorded the same way as ``error`` with
its signal. The child exits when its parent does (it watches its parent process id).

Protocol on the child's stdin/stdout (its own prints and native libraries' output go to
stderr / ``/dev/null``): length-prefixed pickles; the child sends ``("ready", pid)``,
then for each ``("job", CellJob data)`` any number of ``("row", row)`` /
``("files", {name: bytes})`` and ``("done", None)``.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from typing import Any

from polarinterp.threads import PINNED_THREADS

__all__ = ["Executor", "ExecutorDiedError", "main"]

_HEADER = struct.Struct(">Q")
STARTUP_TIMEOUT_S = 300.0


class ExecutorDiedError(RuntimeError):
    """The executor process ended while running a cell (killed, out of memory, crashed)."""


class CellTimeoutError(RuntimeError):
    """A cell ran longer than its ``timeout_s``."""


def _send(fd: int, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    buf = memoryview(_HEADER.pack(len(data)) + data)
    while buf:
        n = os.write(fd, buf)
        buf = buf[n:]


class _Reader:
    """Reads length-prefixed pickles from a pipe, with deadlines."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buf = bytearray()

    def _fill(self, need: int, deadline: float | None) -> bool:
        while len(self.buf) < need:
            if deadline is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CellTimeoutError
                ready, _, _ = select.select([self.fd], [], [], left)
                if not ready:
                    raise CellTimeoutError
            chunk = os.read(self.fd, max(need - len(self.buf), 1 << 16))
            if not chunk:
                return False
            self.buf += chunk
        return True

    def recv(self, deadline: float | None = None) -> Any:
        """The next message; ``None`` at end of file; :class:`CellTimeoutError` after
        ``deadline``."""
        if not self._fill(_HEADER.size, deadline):
            return None
        (n,) = _HEADER.unpack(self.buf[: _HEADER.size])
        if not self._fill(_HEADER.size + n, deadline):
            return None
        data = bytes(self.buf[_HEADER.size : _HEADER.size + n])
        del self.buf[: _HEADER.size + n]
        return pickle.loads(data)


class Executor:
    """The parent's handle on one executor child (started on first use).

    Parameters
    ----------
    where : str
        Names the worker in the rows.
    """

    def __init__(self, where: str = "local") -> None:
        self.where = where
        self.proc: subprocess.Popen[bytes] | None = None
        self.reader: _Reader | None = None
        self.starts = 0
        self.startup_s = 0.0

    def _start(self) -> None:
        env = {**os.environ, **PINNED_THREADS}
        t = time.perf_counter()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "polarinterp.study.executor", self.where],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )
        assert self.proc.stdout is not None
        self.reader = _Reader(self.proc.stdout.fileno())
        try:
            msg = self.reader.recv(time.monotonic() + STARTUP_TIMEOUT_S)
        except CellTimeoutError:
            self.close()
            raise ExecutorDiedError(
                f"the executor did not start within {STARTUP_TIMEOUT_S} s"
            ) from None
        if msg is None or msg[0] != "ready":
            code = self.proc.wait()
            self.proc = None
            raise ExecutorDiedError(f"the executor exited during startup (exit status {code})")
        self.starts += 1
        self.startup_s = time.perf_counter() - t

    def alive(self) -> bool:
        """Whether the child is running."""
        return self.proc is not None and self.proc.poll() is None

    def run(self, job: dict[str, Any], timeout: float | None) -> dict[str, Any]:
        """Run one job; the outcome ``{"rows", "files", "status", "error", "executor"}``.

        ``status`` is ``ok`` (the rows say how each run went), ``timeout`` or ``died``
        (``error`` then holds the exception; rows received before stay).
        """
        if not self.alive():
            self._start()
        assert self.proc is not None and self.proc.stdin is not None and self.reader
        info = {"pid": self.proc.pid, "starts": self.starts, "startup_s": self.startup_s}
        rows: list[dict[str, Any]] = []
        files: dict[str, bytes] = {}
        try:
            _send(self.proc.stdin.fileno(), ("job", job))
        except OSError:
            return self._died(rows, files, info)
        deadline = None if timeout is None else time.monotonic() + float(timeout)
        while True:
            try:
                msg = self.reader.recv(deadline)
            except CellTimeoutError:
                self.close()
                err = CellTimeoutError(
                    f"cell {job['index']} exceeded timeout_s = {timeout:g} s; its process "
                    f"was killed after {len(rows)} finished run(s)"
                )
                return {"rows": rows, "files": files, "status": "timeout", "error": err,
                        "executor": info}
            if msg is None:
                return self._died(rows, files, info)
            kind, payload = msg
            if kind == "row":
                rows.append(payload)
            elif kind == "files":
                files.update(payload)
            elif kind == "done":
                return {"rows": rows, "files": files, "status": "ok", "error": None,
                        "executor": info}

    def _died(self, rows: list[Any], files: dict[str, bytes], info: dict[str, Any]) -> dict:
        assert self.proc is not None
        code = self.proc.wait()
        self.proc = None
        how = (f"killed by signal {signal.Signals(-code).name}" if code < 0
               else f"exit status {code}")
        hint = " (out of memory?)" if code == -signal.SIGKILL else ""
        err = ExecutorDiedError(f"the cell's process died ({how}){hint}")
        return {"rows": rows, "files": files, "status": "died", "error": err, "executor": info}

    def close(self) -> None:
        """Kill the child (if any) and reap it."""
        if self.proc is not None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.kill()
            self.proc.wait()
            for stream in (self.proc.stdin, self.proc.stdout):
                if stream is not None:
                    with contextlib.suppress(OSError):
                        stream.close()
            self.proc = None


def _watch_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(0)
        time.sleep(0.2)


def main(argv: list[str] | None = None) -> int:
    """The child's loop (``python -m polarinterp.study.executor WHERE``)."""
    argv = sys.argv[1:] if argv is None else argv
    where = argv[0] if argv else "local"
    # a terminal's Ctrl-C reaches the process group: the driver stops the study and its
    # executors (a traceback from each was noise); SIGTERM/SIGKILL from the worker as before
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    out = os.dup(1)  # the protocol's channel; fd 1 itself goes to /dev/null
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    sys.stdout = sys.stderr
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    from polarinterp.study.cell import CellJob, CellRunner

    runner = CellRunner(where=where)
    reader = _Reader(0)
    _send(out, ("ready", os.getpid()))
    while True:
        msg = reader.recv()
        if msg is None:
            return 0
        kind, payload = msg
        if kind == "job":
            runner.run(CellJob(**payload), lambda k, v: _send(out, (k, v)))
            _send(out, ("done", None))


if __name__ == "__main__":
    raise SystemExit(main())
