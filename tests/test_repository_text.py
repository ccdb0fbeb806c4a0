"""The repository's own text files: no merge left half done."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SUFFIXES = {".md", ".py", ".yaml", ".yml", ".rst", ".toml", ".txt", ".cfg", ".ini"}
MARKER = re.compile(r"^(<{7}|>{7})( |$)", re.MULTILINE)


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    return [ROOT / p for p in out.splitlines() if Path(p).suffix in SUFFIXES]


def test_no_merge_conflict_markers() -> None:
    files = _tracked()
    assert files
    bad = [f"{p.relative_to(ROOT)}:{s.count(chr(10), 0, m.start()) + 1}"
           for p in files if p.is_file()
           for s in [p.read_text(encoding="utf-8", errors="replace")]
           for m in MARKER.finditer(s)]  # fmt: skip
    assert bad == [], f"merge conflict markers at {', '.join(bad)}"
