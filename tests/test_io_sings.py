"""Directional .sings: tolerant parsing (incl. ``13405-1``), round trip, errors with lines."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from polarinterp.errors import InputError
from polarinterp.io.sings import Singularities, read_sings, write_sings

# byte-for-byte content of avaxman/Directional tutorial/data/fertility.sings
FERTILITY = (
    "2 12\n315 -1\n694 -1 \n2060 -1 \n2775 -1 \n3502 -1 \n5606 -1 \n7759 -1 \n"
    "9068 -1 \n11906 -1 \n12226 -1 \n13050 -1 \n13405-1 \n"
)


def _write(tmp_path: Path, text: str, name: str = "s.sings") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_fertility_glued_line(tmp_path: Path) -> None:
    s = read_sings(_write(tmp_path, FERTILITY))
    assert isinstance(s, Singularities)
    assert s.N == 2
    assert s.vertices.dtype == np.int64 and s.indices.dtype == np.int64
    assert s.vertices.tolist()[-1] == 13405
    assert s.indices.tolist() == [-1] * 12
    assert s.vertices.tolist()[:3] == [315, 694, 2060]
    assert s.as_dict()[13405] == -1


def test_whitespace_blank_lines_and_plus_sign(tmp_path: Path) -> None:
    s = read_sings(_write(tmp_path, "\n  4   3 \n\n 10\t+1\n11 -1\r\n\n12+2\n\n", "a.sing"))
    assert s.N == 4
    assert s.vertices.tolist() == [10, 11, 12]
    assert s.indices.tolist() == [1, -1, 2]


def test_empty_singularity_list(tmp_path: Path) -> None:
    s = read_sings(_write(tmp_path, "4 0\n"))
    assert s.N == 4 and s.vertices.shape == (0,) and s.indices.shape == (0,)


def test_round_trip(tmp_path: Path) -> None:
    p = tmp_path / "out.sings"
    write_sings(p, 4, np.array([5, 9, 2]), np.array([1, -1, 2]))
    assert p.read_text() == "4 3\n5 1\n9 -1\n2 2\n"
    s = read_sings(p)
    assert (s.N, s.vertices.tolist(), s.indices.tolist()) == (4, [5, 9, 2], [1, -1, 2])


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r"s\.sings: empty file"),
        ("4\n", r"line 1: expected the header 'N numSings'"),
        ("0 1\n3 1\n", r"line 1: header needs 1 <= N <= 64"),
        ("4 2\n3 1\n\n5 a\n", r"line 4: expected 'vertex index'.*'5 a'"),
        ("4 1\n51\n", r"line 2: expected 'vertex index'"),
        ("4 1\n3 1 7\n", r"line 2: expected 'vertex index'"),
        ("4 1\n3 1.5\n", r"line 2: expected 'vertex index'"),
        ("4 1\n-3 1\n", r"line 2: vertex id -3 is negative"),
        ("4 3\n3 1\n4 1\n", r"header says 3 singularities but the file has 2"),
        ("4 1\n3 1\n\n4 1\n", r"line 4: extra line, the header says 1 singularities"),
        ("4 2\n3 1\n3 -1\n", r"line 3: vertex 3 is listed twice \(also line 2\)"),
    ],
)
def test_malformed(tmp_path: Path, text: str, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        read_sings(_write(tmp_path, text))


def test_glued_digits_without_sign_are_not_split(tmp_path: Path) -> None:
    # "134051" must not be guessed as 13405 1 (or any other split)
    with pytest.raises(InputError, match=r"line 2"):
        read_sings(_write(tmp_path, "2 1\n134051\n"))


def test_vertex_range_checked_against_mesh(tmp_path: Path) -> None:
    p = _write(tmp_path, FERTILITY)
    with pytest.raises(
        InputError, match=r"line 13: vertex 13405 is out of range, the mesh has 13100"
    ):
        read_sings(p, n_vertices=13100)
    assert read_sings(p, n_vertices=13406).vertices.size == 12


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.sings: file not found"):
        read_sings(tmp_path / "nope.sings")


@pytest.mark.parametrize(
    ("N", "v", "i", "pattern"),
    [
        (0, [1], [1], r"N must be an integer >= 1"),
        (4, [1, 2], [1], r"equal length"),
        (4, [-1], [1], r"vertex id -1 is negative"),
        (4, [1.5], [1], r"vertices must be integers"),
    ],
)
def test_write_refuses_bad_input(
    tmp_path: Path, N: int, v: list[float], i: list[int], pattern: str
) -> None:
    p = tmp_path / "bad.sings"
    with pytest.raises(InputError, match=pattern):
        write_sings(p, N, np.array(v), np.array(i))
    assert not p.exists()


@pytest.mark.parametrize("text, needle", [
    ("4 1\n" + "9" * 5000 + " 1\n", "line 2: '99999"),
    ("4 1\n3 99999999999999999999999\n", "line 2: '99999999999999999999999' has more than 18"),
    ("99999999999999999999 0\n", "line 1: '99999999999999999999' has more than 18 digits"),
    ("100 0\n", "header needs 1 <= N <= 64"),
])  # fmt: skip
def test_numbers_beyond_int64_or_n_beyond_the_limit_are_refused(tmp_path, text, needle) -> None:
    """int() refused 5000 digits (ValueError), numpy 23 (OverflowError); N = 10^20 was
    accepted though every other reader caps N at 64."""
    with pytest.raises(InputError, match=re.escape(needle)):
        read_sings(_write(tmp_path, text))
