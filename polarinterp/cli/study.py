"""``polarinterp study STUDY.yaml -o DIR [--scheduler ADDRESS] [--workers N] [--sync] [--rerun]
[--retry-failed] [--quiet]``: run a solver comparison study (``docs/study.md``)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from polarinterp.cli.argtypes import strict_int
from polarinterp.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``study`` subcommand."""
    p = sub.add_parser(
        "study",
        help="run every cell of a study file on Dask; write results.parquet, results.csv, "
        "summary.md and plots",
        description="Validate and resolve every cell of STUDY, then run the cells that "
        "DIR has no rows for yet, on a local Dask cluster (default: one worker process "
        "per core, one thread each, BLAS threads pinned to 1), on the cluster of "
        "--scheduler, or in this process (--sync). Each finished cell's rows are written "
        "at once (DIR/rows/), DIR/results.parquet and DIR/results.csv are rewritten as "
        "cells finish, DIR/summary.md and DIR/plots/ at the end. An invalid study prints "
        "one line, writes nothing and exits with status 2.",
    )
    p.add_argument("study", metavar="STUDY", help="YAML study file")
    p.add_argument("-o", "--output", metavar="DIR", required=True,
                   help="results directory (created; reused to resume)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a running Dask scheduler, e.g. tcp://host:8786")
    where.add_argument("--sync", action="store_true",
                       help="run the cells one after another in this process (debugging; "
                       "timeout_s is not enforced)")
    p.add_argument("--workers", type=strict_int, metavar="N",
                   help="worker processes of the local cluster (default: the cores)")
    p.add_argument("--rerun", action="store_true", help="run every cell again")
    p.add_argument("--retry-failed", action="store_true",
                   help="run the cells that failed or timed out again")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary line")
    p.set_defaults(func=run)


def _line(stats: dict[str, Any], out: str) -> str:
    st = stats.get("status", {})
    parts = [f"{st.get('ok', 0)} ok"]
    if st.get("error"):
        parts.append(f"{st['error']} failed")
    if st.get("timeout"):
        parts.append(f"{st['timeout']} timed out")
    extra = []
    if stats.get("skipped_done"):
        extra.append(f"{stats['skipped_done']} done before")
    if stats.get("skipped_missing"):
        extra.append(f"{stats['skipped_missing']} skipped: missing files")
    cache = stats.get("cache", {})
    hits, misses = cache.get("hit", 0), cache.get("miss", 0)
    return (
        f"polarinterp: study '{stats.get('name')}': {stats.get('cells')} cells — "
        + ", ".join(parts) + (f" ({'; '.join(extra)})" if extra else "")
        + (f"; ran {stats.get('ran', 0)} in {stats.get('wall_s', 0.0):.1f} s on "
           f"{stats.get('workers', 1)} worker(s); mesh cache {hits} hits / {misses} misses"
           if stats.get("ran") else "; nothing left to run (--rerun runs every cell)")
        + f"; wrote {out}"
    )


def run(args: argparse.Namespace) -> int:
    """Run the study; 0 when every cell ran (failed cells included), 2 on bad input."""
    from polarinterp.config import ConfigValidationError
    from polarinterp.study import load_study
    from polarinterp.study.api import run_study
    from polarinterp.study.progress import RichStudyProgress, StudyProgress

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers must be at least 1")
    if args.workers is not None and (args.scheduler or args.sync):
        raise InputError("--workers applies to the local cluster only")
    try:
        study = load_study(args.study)
    except ConfigValidationError as err:
        issues = [str(i) for i in err.issues]
        more = (f" (and {len(issues) - 1} more; see polarinterp validate {args.study})"
                if len(issues) > 1 else "")
        raise InputError((issues[0] if issues else str(err)).replace("\n", " ") + more) from None
    show = not args.quiet and sys.stderr.isatty()
    progress = RichStudyProgress() if show else StudyProgress()
    if not args.quiet and study.skipped:
        sys.stderr.write(f"polarinterp: {len(study.skipped)} cell(s) skipped: "
                         f"{study.skipped[0][1]}" + (" …" if len(study.skipped) > 1 else "")
                         + "\n")
    df = run_study(study, output=args.output, scheduler=args.scheduler,
                   workers=args.workers, sync=args.sync, rerun=args.rerun,
                   retry_failed=args.retry_failed, progress=progress)
    if not args.quiet:
        sys.stderr.write(_line(df.attrs.get("study", {}), args.output) + "\n")
    return 0

