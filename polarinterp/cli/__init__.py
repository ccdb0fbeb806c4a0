"""The ``polarinterp`` command line.

Each subcommand lives in its own module ``polarinterp.cli.<name>`` exposing
``register(subparsers) -> None``; the parser it adds sets ``func(args) -> int``.
User mistakes raise :class:`polarinterp.errors.PolarInterpError`: they are printed
as one line on stderr and the process exits with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from polarinterp import __version__
from polarinterp.errors import PolarInterpError

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "analyze",
    "design",
    "plugins",
    "validate",
    "schema",
    "run",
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
    try:
        return int(args.func(args) or 0)
    except PolarInterpError as err:
        sys.stderr.write(f"polarinterp: error: {err}\n")
        return err.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("polarinterp: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
