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
import signal
import sys
import warnings
from collections.abc import Iterator, Sequence

from polarinterp import __version__
from polarinterp.errors import (
    Interrupted,
    NumericalError,
    PolarInterpError,
    PolarInterpWarning,
    ResourceError,
)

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
        sys.stderr.write(f"polarinterp: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every subcommand registered."""
    parser = _Parser(prog="polarinterp", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"polarinterp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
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


@contextlib.contextmanager
def _signals_as_exceptions() -> Iterator[None]:
    """SIGTERM / SIGHUP raise :class:`Interrupted` (main thread only; restored after)."""
    try:
        saved = [(sig, signal.signal(sig, _raise_interrupted)) for sig in _SIGNALS]
    except ValueError:  # not the main thread of the main interpreter
        yield
        return
    try:
        yield
    finally:
        for sig, old in saved:
            signal.signal(sig, old)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    if issubclass(category, PolarInterpWarning):
        sys.stderr.write(f"polarinterp: warning: {' '.join(str(message).split())}\n")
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``polarinterp`` script; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (exit 2) and --help / --version (exit 0)
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    args.fresh_process = argv is None  # the script itself: its start-up is this command's
    import numpy as np

    _received.clear()
    try:
        with (
            _signals_as_exceptions(),
            warnings.catch_warnings(),
            np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"),
        ):
            warnings.showwarning = _show_warning
            warnings.simplefilter("always", PolarInterpWarning)
            warnings.filterwarnings("error", category=RuntimeWarning)
            return int(args.func(args) or 0)
    except BaseException as exc:  # the CLI boundary: classify or re-raise
        return _report(exc)


def _report(exc: BaseException) -> int:
    """Print the one line for ``exc`` and return the exit status (re-raise bugs)."""
    if _received or isinstance(exc, Interrupted):
        signum = _received[0] if _received else exc.signum  # type: ignore[attr-defined]
        sys.stderr.write(f"polarinterp: terminated by {signal.Signals(signum).name}\n")
        return 128 + signum
    if isinstance(exc, KeyboardInterrupt):
        sys.stderr.write("polarinterp: interrupted\n")
        return 130
    if isinstance(exc, PolarInterpError):
        sys.stderr.write(f"polarinterp: error: {' '.join(str(exc).splitlines())}\n")
        return exc.exit_code
    if isinstance(exc, (FloatingPointError, RuntimeWarning)):
        sys.stderr.write(f"polarinterp: error: {_numerical(exc)}\n")
        return NumericalError.exit_code
    if isinstance(exc, MemoryError):
        msg = ResourceError(f"out of memory ({' '.join(str(exc).split()) or 'allocation failed'})")
        sys.stderr.write(f"polarinterp: error: {msg}\n")
        return ResourceError.exit_code
    if isinstance(exc, OSError):
        sys.stderr.write(f"polarinterp: error: {_os_line(exc)}\n")
        return 2
    raise exc


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
