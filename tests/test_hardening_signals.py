"""SIGTERM and SIGKILL at a random point of ``polarinterp run``: nothing is left behind.

SIGTERM is handled like SIGINT (exit 143 = 128 + 15, one line, temporary output
removed). SIGKILL cannot be handled: the next run into the same directory removes the
dead run's temporary directory and says so in one line. An existing output directory is
never touched by an interrupted run. The kill time is drawn from a seeded generator after
the run's temporary directory has appeared, so the signal lands mid-work.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="POSIX signals")

CONFIG = (
    "mesh: icosphere:4\nN: 4\nframes: 60\nkeyframes:\n"
    "  - design: {method: smoothest}\n"
    "  - design: {method: smoothest, constraints: [{face: 0, angle: 0.5}]}\n"
)


def _hidden(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


def _start(cfg: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "polarinterp", "run", str(cfg), "-o", str(out), "-q", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _kill_mid_run(proc: subprocess.Popen[str], parent: Path, sig: int, rng: random.Random) -> str:
    """Wait for the temporary output to appear, then a random delay, then signal."""
    deadline = time.monotonic() + 120
    while not _hidden(parent):
        if proc.poll() is not None or time.monotonic() > deadline:
            _, err = proc.communicate()
            pytest.fail(f"run ended before its temporary output appeared: {err}")
        time.sleep(0.01)
    time.sleep(rng.uniform(0.0, 1.0))
    if proc.poll() is None:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    if proc.returncode in (0, -signal.SIGTERM) and not _hidden(parent):
        # finished (or exiting after main returned) before the signal could be handled
        pytest.skip("the run finished before the signal landed (machine faster than expected)")
    return err


@pytest.fixture
def setup(tmp_path: Path) -> tuple[Path, Path]:
    cfg_dir = tmp_path / "cfg"
    cfg_dir.mkdir()
    cfg = cfg_dir / "c.yaml"
    cfg.write_text(CONFIG)
    parent = tmp_path / "runs"
    parent.mkdir()
    return cfg, parent


@pytest.mark.parametrize("seed", [1])
def test_sigterm_mid_run_leaves_nothing(setup, seed: int) -> None:
    cfg, parent = setup
    proc = _start(cfg, parent / "out")
    err = _kill_mid_run(proc, parent, signal.SIGTERM, random.Random(seed))
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines() == ["polarinterp: terminated by SIGTERM"], err
    assert list(parent.iterdir()) == []


@pytest.mark.parametrize("seed", [2])
def test_sigterm_keeps_existing_output(setup, seed: int) -> None:
    cfg, parent = setup
    out = parent / "out"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    (out / ".polarinterp").write_text('{"command": "run"}\n')  # an earlier run's output
    proc = _start(cfg, out, "--overwrite")
    err = _kill_mid_run(proc, parent, signal.SIGTERM, random.Random(seed))
    assert proc.returncode == 143, err
    assert sorted(p.name for p in parent.iterdir()) == ["out"]
    assert sorted(p.name for p in out.iterdir()) == [".polarinterp", "keep.txt"]
    assert (out / "keep.txt").read_text() == "precious"


@pytest.mark.parametrize("seed", [3])
def test_sigkill_debris_is_removed_by_the_next_run(setup, seed: int) -> None:
    cfg, parent = setup
    out = parent / "out"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    (out / ".polarinterp").write_text('{"command": "run"}\n')  # an earlier run's output
    proc = _start(cfg, out, "--overwrite")
    _kill_mid_run(proc, parent, signal.SIGKILL, random.Random(seed))
    assert proc.returncode == -signal.SIGKILL
    debris = _hidden(parent)
    assert debris, "SIGKILL mid-run leaves the temporary directory (nothing can remove it)"
    assert (out / "keep.txt").read_text() == "precious"  # existing output untouched
    nxt = subprocess.run(
        [sys.executable, "-m", "polarinterp", "run", str(cfg), "-o", str(parent / "other"), "-q"],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert nxt.returncode == 0, nxt.stderr
    lines = [ln for ln in nxt.stderr.splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("polarinterp: warning: "), nxt.stderr
    assert "cleaned up after interrupted runs" in lines[0] and debris[0] in lines[0]
    assert sorted(p.name for p in parent.iterdir()) == ["other", "out"]
    assert sorted(p.name for p in out.iterdir()) == [".polarinterp", "keep.txt"]
    assert os.path.isfile(parent / "other" / "report.json")


_METIS_SCRIPT = r"""
import os, signal, subprocess, sys, time
import polarinterp.cli as cli
import polarinterp.cli.validate as validate

def command(args):
    import pymetis
    import scipy.sparse as sp

    assert signal.SIGTERM in signal.pthread_sigmask(signal.SIG_BLOCK, [])  # blocked here
    n = 500  # a 250k-vertex grid: an ordering takes about a second
    path = sp.diags([1.0, 1.0], [-1, 1], (n, n))
    g = (sp.kron(sp.eye(n), path) + sp.kron(path, sp.eye(n))).tocsr()
    adjacency = pymetis.CSRAdjacency(g.indptr, g.indices)

    t0 = time.time()
    pymetis.nested_dissection(adjacency)  # how long one ordering takes here
    print("metis seconds", time.time() - t0, flush=True)
    # another process sends the signal a quarter into the next ordering (METIS holds the
    # GIL: no thread of ours could)
    delay = (time.time() - t0) / 4
    subprocess.Popen(["sh", "-c", f"sleep {delay:.3f}; echo signal sent $(date +%s.%N); "
                      f"kill -TERM {os.getpid()}"])  # fmt: skip
    print("metis started", time.time(), flush=True)
    pymetis.nested_dissection(adjacency)
    time.sleep(10)
    print("signal lost", flush=True)
    return 0

validate.run = command
sys.argv = ["polarinterp", "validate", "unused.yaml"]
sys.exit(cli.main())
"""


def test_sigterm_during_metis_waits_for_it_and_then_stops_the_run(tmp_path: Path) -> None:
    """METIS (GKlib) takes SIGTERM for its own error signal while it orders a matrix:
    delivered there, the signal was lost (pymetis: 'Caught an unknown exception!', exit 1)
    or the heap corrupted (an abort). The command line blocks SIGTERM in every thread and
    hands it to the main thread between bytecodes: METIS finishes, then the command stops
    with 143 (the signal lands a quarter into an ordering whose length was measured)."""
    pytest.importorskip("pymetis")
    script = tmp_path / "metis_sigterm.py"
    script.write_text(_METIS_SCRIPT)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path, check=False)  # fmt: skip
    assert proc.returncode == 143, proc.stderr  # not pymetis' RuntimeError, not an abort
    assert proc.stderr.strip().splitlines()[-1] == "polarinterp: terminated by SIGTERM"
    t = {ln.rsplit(" ", 1)[0]: float(ln.rsplit(" ", 1)[1]) for ln in proc.stdout.splitlines()}
    assert set(t) == {"metis seconds", "metis started", "signal sent"}, proc.stdout
    if not 0 < t["signal sent"] - t["metis started"] < 0.8 * t["metis seconds"]:
        pytest.skip("the signal did not land while METIS ran (machine too irregular)")
