"""The ``polarinterp`` command line.

Each subcommand lives in its own module ``polarinterp.cli.<name>`` exposing
``register(subparsers) -> None``; the parser it adds sets ``func(args) -> int``.
User mistakes raise :class:`polarinterp.errors.PolarInterpError`: they are printed
as one line on stderr and the process exits with status 2, without a traceback.

:func:`main` is the boundary where the rest of the contract is enforced (see
``docs/errors.md``):

- numpy floating-point warnings (overflow, invalid, divide by zero) are turned into
  errors while a command runs and reported as one
  :class:`~polarinterp.errors.NumericalError` line, so no ``RuntimeWarning`` lines
  precede an error;
- an :class:`OSError` that escaped (a path the OS refuses) is one line naming the path
  and the cause; a :class:`MemoryError` is one :class:`~polarinterp.errors.ResourceError`
  line;
- SIGTERM and SIGHUP are handled like SIGINT: the signal raises
  :class:`~polarinterp.errors.Interrupted` in the main thread, every temporary output is
  removed on the way out, and the exit status is ``128 + signal`` (130 for SIGINT, 143
  for SIGTERM, 129 for SIGHUP), as a shell reports a process killed by that signal;
- :class:`~polarinterp.errors.PolarInterpWarning` warnings (inaccurate solver statuses,
  stale temporary outputs removed) are printed as ``polarinterp: warning: …`` lines.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

from polarinterp import __version__
from polarinterp.errors import (
    Interrupted,
    NumericalError,
    PolarInterpError,
    PolarInterpWarning,
    ResourceError,
)
from polarinterp.threads import pin_threads

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "analyze",
    "design",
    "plugins",
    "validate",
    "schema",
    "run",
    "new_plugin",
    "study",
    "render",
    "view",
)


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors reported on one line, exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"polarinterp: error: {printable(message)}\n")
        raise SystemExit(2)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """Return the top-level parser with every subcommand registered.

    With ``argv`` whose first word is a subcommand's name (``new-plugin`` is the module
    ``new_plugin``), only that subcommand is registered: its module alone is imported
    (importing all of them took 0.17 s of every command's start-up, ``new_plugin`` and
    the modules it pulls in most of it). Parsing such an ``argv`` and its outputs
    (``run --help``, a usage error of ``run``) are the same either way: the top-level
    usage names ``COMMAND``, not the list. Any other ``argv`` (``--help``, no command, an
    unknown one) gets every subcommand, for the top-level help and the error's choices.
    """
    parser = _Parser(prog="polarinterp", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"polarinterp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    first = argv[0] if argv else None
    names = tuple(n for n in COMMANDS if n.replace("_", "-") == first) or COMMANDS
    for name in names:
        importlib.import_module(f"polarinterp.cli.{name}").register(sub)
    return parser


_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)


#: The signal received during this command (a C extension can wrap the exception the
#: handler raises, e.g. an ImportError "initialization failed"; the flag still tells).
_received: list[int] = []


def _raise_interrupted(signum: int, frame: object) -> None:
    # a second signal while cleaning up must not interrupt the cleanup
    for sig in _SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    _received.append(signum)
    raise Interrupted(signum)


#: Commands whose signals reach Python only between bytecodes (:class:`_SignalWaiter`).
#: Not those that start processes (``study``'s Dask workers, ``render``'s ffmpeg): a
#: child inherits the signal mask, and theirs must stay deliverable.
_DEFERRED_COMMANDS = frozenset({"run", "design", "analyze", "validate"})


class _SignalWaiter:
    """Takes SIGTERM / SIGHUP in a thread of its own and hands them to the main thread.

    The signals are blocked in every thread (the mask is set before numpy, scipy and
    their BLAS threads start, and threads inherit it); this thread waits for them
    (``sigwait``) and calls the Python handler in the main thread through
    ``_thread.interrupt_main``, which runs at the next bytecode there. So no signal ever
    lands inside native code: METIS (GKlib) takes SIGTERM for its own error signal while
    it computes an ordering and jumps out of itself (seen as a lost signal, or a double
    free), and an asynchronous signal in a BLAS thread could reach its handler.
    """

    def __init__(self) -> None:
        import threading

        self._stopping = False
        self._old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        self._thread = threading.Thread(target=self._wait, name="polarinterp-signals",
                                        daemon=True)  # fmt: skip
        self._thread.start()

    def _wait(self) -> None:
        import _thread

        while True:
            signum = signal.sigwait(set(_SIGNALS))
            if self._stopping:
                return
            _thread.interrupt_main(signum)  # no-op once the handler is SIG_IGN

    def close(self) -> None:
        """Stop the thread; the caller restores the handlers, then :meth:`unblock`."""
        self._stopping = True
        if self._thread.ident is not None and self._thread.is_alive():
            signal.pthread_kill(self._thread.ident, _SIGNALS[0])
            self._thread.join(timeout=5)

    def unblock(self) -> None:
        signal.pthread_sigmask(signal.SIG_SETMASK, self._old)


@contextlib.contextmanager
def _signals_as_exceptions(deferred: bool = False) -> Iterator[None]:
    """SIGTERM / SIGHUP raise :class:`Interrupted` (main thread only; restored after).

    ``deferred`` (the ``polarinterp`` script itself): the signals reach the main thread
    only between Python bytecodes, through :class:`_SignalWaiter`; call it before
    anything starts a thread.
    """
    try:
        saved = [(sig, signal.signal(sig, _raise_interrupted)) for sig in _SIGNALS]
    except ValueError:  # not the main thread of the main interpreter
        yield
        return
    waiter = None
    if deferred and _SIGNALS and hasattr(signal, "pthread_sigmask"):
        waiter = _SignalWaiter()
    try:
        yield
    finally:
        if waiter is not None:
            waiter.close()
        for sig, old in saved:
            signal.signal(sig, old)
        if waiter is not None:
            waiter.unblock()


#: Longest message line the command line prints: a user's string of megabytes (a mesh
#: path, a name) echoed in it is cut in the middle (the start names the file or key,
#: the end says what is wrong).
MAX_LINE = 2000


def printable(text: str) -> str:
    """``text`` on one terminal line: whitespace runs (newlines too) as one space, other
    control characters (ESC of a colour code in a file name, a NUL) as escapes ``\\x1b``,
    and at most :data:`MAX_LINE` characters (the middle of a longer one left out, said)."""
    flat = " ".join(str(text).split())
    if not flat.isprintable():
        flat = "".join(c if c.isprintable() else repr(c)[1:-1] for c in flat)
    if len(flat) > MAX_LINE:
        cut = len(flat) - MAX_LINE + 40
        head = (MAX_LINE - 40) * 2 // 3
        flat = f"{flat[:head]} …[{cut} characters left out]… {flat[head + cut:]}"
    return flat


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    if issubclass(category, PolarInterpWarning):
        sys.stderr.write(f"polarinterp: warning: {printable(str(message))}\n")
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


_default_showwarning = warnings.showwarning


def _numerical(err: BaseException) -> NumericalError:
    return NumericalError(
        f"floating-point failure in the numerics ({' '.join(str(err).split())}); the input's "
        "magnitudes are probably out of range (see docs/errors.md)"
    )


def _os_line(err: OSError) -> str:
    where = err.filename if err.filename is not None else "file system"
    return f"{where}: {err.strerror or err}"


def _stdout_gone() -> bool:
    """Whether standard output is a pipe whose reader has closed it (its end polls as
    an error or hang-up)."""
    try:
        import select

        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        gone = select.POLLERR | select.POLLHUP  # Linux sets POLLERR; BSDs may set POLLHUP
        return any(events & gone for _, events in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll (Windows) or no descriptor
        return False


def _reader_gone() -> int:
    """Standard output's reader went away (``polarinterp schema | head``): stop quietly,
    with the status of a process ended by SIGPIPE (128 + 13), as a C tool would. Standard
    output is pointed at ``/dev/null`` so that its last flush at exit does not fail too."""
    with contextlib.suppress(OSError, ValueError):  # no file descriptor (a test's capture)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    return 128 + 13


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``polarinterp`` script; returns the exit status."""
    words = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(words)
    try:
        args = parser.parse_args(words)
    except SystemExit as exc:  # usage errors (exit 2) and --help / --version (exit 0)
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    args.fresh_process = argv is None  # the script itself: its start-up is this command's
    _received.clear()
    if sys.stdout is None:  # started without one (``>&-``, pythonw): discarded, as print does
        with open(os.devnull, "w", encoding="utf-8") as devnull:
            sys.stdout = devnull
            try:
                return _main(args)
            finally:
                sys.stdout = None
    return _main(args)


def _main(args: argparse.Namespace) -> int:
    """Run the parsed command at the CLI boundary; returns the exit status."""
    try:
        deferred = args.fresh_process and args.command in _DEFERRED_COMMANDS
        if args.fresh_process and args.command in _DEFERRED_COMMANDS and "numpy" not in sys.modules:
            pin_threads()  # one BLAS thread unless the user set one (polarinterp.threads)
        with _signals_as_exceptions(deferred=deferred):
            import numpy as np  # after the signal mask: BLAS threads inherit it

            status = _command(args, np)
            sys.stdout.flush()  # a reader gone (``| head``) shows here, not at exit
            return status
    except BaseException as exc:  # the CLI boundary: classify or re-raise
        return _report(exc)


def _command(args: argparse.Namespace, np: Any) -> int:
    """Run the subcommand with numpy's floating-point errors and warnings as errors."""
    with (
        warnings.catch_warnings(),
        np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"),
    ):
        warnings.showwarning = _show_warning
        warnings.simplefilter("always", PolarInterpWarning)
        warnings.filterwarnings("error", category=RuntimeWarning)
        return int(args.func(args) or 0)


#: Set to ``1`` to print the traceback of an error before its one line (a plugin's author
#: looking for where their code failed; the line and the exit status stay the same).
TRACEBACK_ENV = "POLARINTERP_TRACEBACK"


def _report(exc: BaseException) -> int:
    """Print the one line for ``exc`` and return the exit status (re-raise bugs)."""
    handled = (PolarInterpError, FloatingPointError, RuntimeWarning, MemoryError, OSError)
    if (isinstance(exc, handled) and not isinstance(exc, BrokenPipeError)  # bugs: Python's
            and os.environ.get(TRACEBACK_ENV, "").strip().lower() in {"1", "true", "yes", "on"}):
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
    if _received or isinstance(exc, Interrupted):
        signum = _received[0] if _received else exc.signum  # type: ignore[attr-defined]
        sys.stderr.write(f"polarinterp: terminated by {signal.Signals(signum).name}\n")
        return 128 + signum
    if isinstance(exc, KeyboardInterrupt):
        sys.stderr.write("polarinterp: interrupted\n")
        return 130
    if isinstance(exc, BrokenPipeError) and exc.filename is None and _stdout_gone():
        return _reader_gone()
    if isinstance(exc, PolarInterpError):
        sys.stderr.write(f"polarinterp: error: {printable(str(exc))}\n")
        return exc.exit_code
    if isinstance(exc, (FloatingPointError, RuntimeWarning)):
        sys.stderr.write(f"polarinterp: error: {_numerical(exc)}\n")
        return NumericalError.exit_code
    if isinstance(exc, MemoryError):
        msg = ResourceError(f"out of memory ({' '.join(str(exc).split()) or 'allocation failed'})")
        sys.stderr.write(f"polarinterp: error: {msg}\n")
        return ResourceError.exit_code
    if isinstance(exc, OSError):
        sys.stderr.write(f"polarinterp: error: {printable(_os_line(exc))}\n")
        return 2
    raise exc


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
