"""The scale-out path: ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1,
``polarinterp study --scheduler``, and one worker killed (SIGKILL) while it runs a cell.

Every process is started in its own session and killed (with its children, the executor
processes) in the fixture's ``finally``, also when the test fails.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest
from study_helpers import base_config, write_study

distributed = pytest.importorskip("distributed")
POLARINTERP = [sys.executable, "-c", "from polarinterp.cli import main; raise SystemExit(main())"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask() -> list[str]:
    exe = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    if exe is None:
        pytest.skip("the dask command line is not installed")
    return [exe]


@pytest.fixture
def processes():
    """Start processes (each in its own session); all are killed at the end."""
    started: list[subprocess.Popen] = []

    def start(cmd: list[str], **kw) -> subprocess.Popen:
        p = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, **kw)
        started.append(p)
        return p

    try:
        yield start
    finally:
        for p in started:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


def test_scheduler_and_workers_survive_a_killed_worker(tmp_path, processes):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    processes([*_dask(), "scheduler", "--host", "127.0.0.1", "--port", str(port),
               "--no-dashboard"])
    workers = [
        processes([*_dask(), "worker", address, "--nthreads", "1", "--no-nanny",
                   "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", "60",
                   "--name", f"w{i}"])
        for i in range(2)
    ]
    frames = [24, 25, 26, 27, 28, 29, 30, 31]
    path = write_study(tmp_path, axes={"frames": frames}, base=base_config(mesh="icosphere:4"),
                       warmup="none")
    out = tmp_path / "out"
    client = distributed.Client(address, timeout=60)
    try:
        client.wait_for_workers(2, timeout=60)
        pid_of = client.run(os.getpid)
        driver = processes([*POLARINTERP, "study", str(path), "-o", str(out),
                            "--scheduler", address, "-q"])

        def executing(dask_worker):
            return [str(ts.key) for ts in dask_worker.state.executing]

        victim = keys = None
        deadline = time.monotonic() + 90
        while victim is None and time.monotonic() < deadline and driver.poll() is None:
            running = client.run(executing)
            for addr, ks in running.items():
                kids = psutil.Process(pid_of[addr]).children()
                # a cell is executing there, in its (started) executor process
                if ks and kids and any("executor" in " ".join(k.cmdline()) for k in kids):
                    victim, keys, children = addr, ks, kids
                    break
            time.sleep(0.05)
        assert victim is not None, "no worker was seen running a cell"
        os.kill(pid_of[victim], signal.SIGKILL)
        killed_cells = {int(k.split("-")[2]) for k in keys}
        assert driver.wait(timeout=120) == 0
        _, alive = psutil.wait_procs(children, timeout=10)
        assert not alive, "the killed worker's executor outlived it"
    finally:
        client.close()
    assert workers[0].poll() is not None or workers[1].poll() is not None
    df = pd.read_parquet(out / "results.parquet")
    assert sorted(df["frames"]) == frames  # every cell once, each with its one timed row
    assert (df["cell_status"] == "ok").all()
    assert len(list((out / "rows").glob("[0-9a-f]*.json"))) == len(frames)
    survivor = next(a for a in pid_of if a != victim)
    for cell in killed_cells:  # the interrupted cell ran again on the other worker
        assert set(df.loc[df["cell"] == cell, "worker"]) == {survivor}
