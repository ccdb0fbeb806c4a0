"""``python -m tests.fuzz [--long] [--cases N] [--seed S] [--save DIR] [FORMAT …]``.

Runs the mutation fuzzer (:mod:`tests.fuzz.harness`) and prints per-format counts and
every crash; ``--save DIR`` writes each crashing input there (``<format>-<case>.<ext>``)
to turn into a regression test. ``--long`` is 20,000 cases per format (about 10 minutes
on one core); the default is the CI budget of ``tests/test_fuzz.py``. Exit status 1 if
anything crashed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# `fuzz` is imported the way tests/test_fuzz.py does (tests/ on the path)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fuzz.harness import FORMATS, fuzz

CI_CASES = 300
LONG_CASES = 20_000


def main() -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(prog="python -m tests.fuzz", description=__doc__.splitlines()[0])
    ap.add_argument("formats", nargs="*", metavar="FORMAT", help=", ".join(FORMATS))
    ap.add_argument("--long", action="store_true", help=f"{LONG_CASES} cases per format")
    ap.add_argument("--cases", type=int, help="cases per format (overrides --long)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", type=Path, help="directory for crashing inputs")
    args = ap.parse_args()
    n = args.cases or (LONG_CASES if args.long else CI_CASES)
    bad = sorted(set(args.formats) - set(FORMATS))
    if bad:
        ap.error(f"unknown format {bad[0]!r}; choose from {', '.join(FORMATS)}")
    formats = tuple(args.formats) or FORMATS
    rep = fuzz(n, seed=args.seed, formats=formats)
    for fmt in formats:
        print(f"{fmt:9s} ok {rep.ok[fmt]:6d}  refused {rep.refused[fmt]:6d}")
    t, fmt, i = rep.slowest
    print(f"{rep.seconds:.1f} s; slowest case {t:.3f} s ({fmt} #{i})")
    for c in rep.crashes:
        print(f"CRASH {c.fmt} #{c.case}: {c.error} at {c.where}")
        if args.save:
            args.save.mkdir(parents=True, exist_ok=True)
            (args.save / f"{c.fmt}-{c.case}.{c.fmt}").write_bytes(c.data)
    return 1 if rep.crashes else 0


if __name__ == "__main__":
    raise SystemExit(main())
