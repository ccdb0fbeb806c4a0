"""The parser for one subcommand registers (imports) only that subcommand's module."""

from __future__ import annotations

import subprocess
import sys

import pytest

from polarinterp.cli import COMMANDS, build_parser


@pytest.mark.parametrize("name", COMMANDS)
def test_one_command_parser_parses_and_helps_as_the_full_one(name: str, capsys) -> None:
    word = name.replace("_", "-")
    outs = []
    for parser in (build_parser(), build_parser([word, "--help"])):
        with pytest.raises(SystemExit):
            parser.parse_args([word, "--help"])
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1] and outs[0].startswith(f"usage: polarinterp {word}")


def test_run_parses_the_same_with_one_command_registered() -> None:
    argv = ["run", "c.yaml", "-o", "out", "--rawfield"]
    assert vars(build_parser(argv).parse_args(argv)) == vars(build_parser().parse_args(argv))


@pytest.mark.parametrize("argv", [[], ["--help"], ["bogus"], ["new_plugin"], ["-h", "run"]])
def test_other_words_get_every_command(argv: list[str]) -> None:
    sub = build_parser(argv)._subparsers._group_actions[0]  # type: ignore[union-attr]
    assert list(sub.choices) == [n.replace("_", "-") for n in COMMANDS]


def test_run_start_up_imports_no_other_command() -> None:
    code = (
        "import sys\n"
        "from polarinterp.cli import build_parser\n"
        "build_parser(['run', 'c.yaml', '-o', 'out'])\n"
        "print(sorted(m for m in sys.modules if m.startswith('polarinterp.cli.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['polarinterp.cli.run']"
