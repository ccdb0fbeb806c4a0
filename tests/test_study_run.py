"""Running studies: a real LocalCluster (2 worker processes), failures and time limits, resume.

Everything listens on 127.0.0.1 only; the cluster fixture closes the cluster (and with it
the workers' executor processes) even when a test fails.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import psutil
import pytest
from study_helpers import TORUS_KEYS, base_config, write_study

from polarinterp.cli import main
from polarinterp.study import load_study, run_study
from polarinterp.study.progress import RichStudyProgress, StudyProgress

distributed = pytest.importorskip("distributed")
POLARINTERP = [sys.executable, "-c", "from polarinterp.cli import main; raise SystemExit(main())"]


@pytest.fixture(scope="module")
def client():
    """A LocalCluster of 2 worker processes (one thread each) on 127.0.0.1."""
    import logging

    from polarinterp.threads import PINNED_THREADS

    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None, silence_logs=logging.ERROR, env=dict(PINNED_THREADS),
    )
    c = distributed.Client(cluster)
    try:
        yield c
    finally:
        pids = list(c.run(os.getpid).values())
        kids = [k for p in pids if psutil.pid_exists(p)
                for k in psutil.Process(p).children(recursive=True)]
        c.close()
        cluster.close()
        _, alive = psutil.wait_procs(kids, timeout=10)
        assert not alive, f"executor processes left behind: {alive}"


def _two_meshes(tmp_path, **extra):
    return write_study(
        tmp_path,
        axes={
            "backends.poisson": ["scipy-direct", "cholespy"],
            "stages.matcher": ["lp", "flow"],
            "mesh": ["icosphere:2", "torus:12"],
            "keyframes": {"values": [base_config()["keyframes"], TORUS_KEYS],
                          "labels": ["sphere", "torus"]},
        },
        zip=[["mesh", "keyframes"]],
        repeats=2,
        **extra,
    )


class Recording(StudyProgress):
    """Records what the driver reports."""

    def __init__(self) -> None:
        self.running_counts: list[int] = []
        self.finished_cells: list[tuple[int, str]] = []
        self.total = None

    def start(self, total, workers, done_before):
        self.total = (total, workers, done_before)

    def running(self, n):
        self.running_counts.append(n)

    def finished(self, cell, status, message=None):
        self.finished_cells.append((cell.index, status))


def test_local_cluster_rows_match_polarinterp_run(client, tmp_path):
    path = _two_meshes(tmp_path)
    out = tmp_path / "out"
    progress = Recording()
    df = run_study(path, client, output=out, progress=progress)
    assert progress.total == (8, 2, 0)
    assert sorted(progress.finished_cells) == [(i, "ok") for i in range(8)]
    assert max(progress.running_counts) >= 1  # the workers' start events arrived
    study = load_study(path)
    assert len(study.cells) == 8
    # every cell: 2 timed runs; one cold warm-up per worker, mesh and Poisson backend
    timed = df[df["timed"]]
    assert timed.groupby("cell").size().to_dict() == {c.index: 2 for c in study.cells}
    assert (df["status"] == "ok").all() and (df["cell_status"] == "ok").all()
    assert set(df["fingerprint"]) == {c.fingerprint for c in study.cells}
    warm = df[df["repeat"] == -1]
    assert (warm["phase"] == "cold").all() and (warm["mesh_cache"] == "miss").all()
    assert (timed["phase"] == "warm").all() and (timed["mesh_cache"] == "hit").all()
    groups = df.groupby(["worker", "mesh", "backends.poisson"]).ngroups
    assert len(warm) == groups < len(study.cells)  # the matchers shared the prepared mesh
    assert df["worker"].nunique() == 2  # the four mesh groups were spread over both workers
    assert (df["blas_threads"] == "1").all()
    for col in ("seconds.total", "seconds.pipeline", "seconds.matcher", "peak_rss_mib",
                "matcher.objective", "synchronizer.status", "mean_angle_change",
                "linear.mean_angle_change", "version.numpy", "cpu_model"):
        assert col in df.columns, col
    assert (timed["seconds.pipeline"] > 0).all() and (timed["peak_rss_mib"] > 10).all()
    on_disk = pd.read_parquet(out / "results.parquet")
    assert len(on_disk) == len(df) and list(on_disk.columns) == list(df.columns)
    assert len(pd.read_csv(out / "results.csv")) == len(df)
    summary = (out / "summary.md").read_text()
    assert "## `backends.poisson` (reference: `scipy-direct`)" in summary
    assert "Fastest choice keeping every quality metric" in summary
    assert (out / "plots" / "stages-backends-poisson.png").stat().st_size > 1000
    # one cell as a single `polarinterp run`: same fingerprint, same metrics and statuses
    cell = study.cells[7]
    cfg = tmp_path / "cell.yaml"
    cfg.write_text(cell.yaml())
    assert main(["run", str(cfg), "-o", str(tmp_path / "single"), "-q"]) == 0
    report = json.loads((tmp_path / "single" / "report.json").read_text())
    row = timed[timed["cell"] == 7].iloc[0]
    assert report["fingerprint"] == row["fingerprint"] == row["fingerprint_run"]
    m = report["metrics"]
    assert row["singularities_match"] == m["singularities_match"]
    assert row["index_theorem"] == m["index_theorem"]
    assert row["n_mismatched_frames"] == len(m["mismatched_frames"])
    for k in ("keyframe_error", "mean_angle_change", "max_angle_change"):
        assert row[k] == pytest.approx(m[k], rel=1e-9, abs=1e-12), k
    st = report["statuses"][0]
    assert row["matcher.objective"] == pytest.approx(st["matcher"]["objective"], rel=1e-9)
    assert row["synchronizer.status"] == st["synchronizer"]["status"]
    assert row["n_faces"] == report["mesh"]["n_faces"] and row["frames"] == report["frames"]
    lin = report["comparison"]["mean_angle_change"]["linear"]
    assert row["linear.mean_angle_change"] == pytest.approx(lin, rel=1e-9)


def test_failing_and_timing_out_cells_are_recorded(client, tmp_path):
    """Cell 1 fails at run time (a vertex the mesh lacks), cell 2 would take minutes and is
    killed at timeout_s; the other cells complete, on the same workers."""
    bad_keys = [{"design": {"method": "prescribed",
                            "singularities": [{"vertex": 9999, "index": 1}]}},
                base_config()["keyframes"][1]]
    path = write_study(
        tmp_path,
        axes={
            "mesh": ["icosphere:1", "icosphere:1", "icosphere:6", "icosphere:2"],
            "keyframes": {"values": [base_config()["keyframes"], bad_keys,
                                     base_config()["keyframes"], base_config()["keyframes"]],
                          "labels": ["ok", "bad", "slow", "ok2"]},
            "frames": [3, 3, 400, 3],
        },
        zip=[["mesh", "keyframes", "frames"]],
        timeout_s=4,
        warmup="none",
    )
    t0 = time.perf_counter()
    df = run_study(path, client, output=tmp_path / "out")
    assert time.perf_counter() - t0 < 60
    by = df.groupby("cell")["cell_status"].first().to_dict()
    assert by == {0: "ok", 1: "error", 2: "timeout", 3: "ok"}
    err = df[df["cell"] == 1].iloc[0]
    assert err["error_type"] == "InputError" and "vertex 9999 out of range" in err["error_message"]
    slow = df[df["cell"] == 2].iloc[0]
    assert slow["error_type"] == "CellTimeoutError" and "timeout_s = 4 s" in slow["error_message"]
    assert "## Cells that failed" in (tmp_path / "out" / "summary.md").read_text()
    # a rerun skips recorded failures; --retry-failed runs them again
    again = run_study(path, client, output=tmp_path / "out")
    assert again.attrs["study"]["skipped_done"] == 4


def test_resume_after_killing_the_driver(tmp_path):
    """Kill `polarinterp study --sync` after some cells: the rerun runs only the rest."""
    path = write_study(tmp_path, axes={"frames": [20, 21, 22, 23, 24, 25]},
                       base=base_config(mesh="icosphere:4"), warmup="none")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [*POLARINTERP, "study", str(path), "-o", str(out), "--sync", "-q"],
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((out / "rows").glob("[0-9a-f]*.json"))) >= 2:
                break
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    kept = {p.name: p.read_text() for p in (out / "rows").glob("[0-9a-f]*.json")}
    assert 2 <= len(kept) < 6, "the driver finished before it could be interrupted"
    for text in kept.values():  # every finished cell is whole (written atomically)
        assert json.loads(text)["rows"][0]["status"] == "ok"
    df = run_study(path, output=out, sync=True, progress=RichStudyProgress())
    st = df.attrs["study"]
    assert st["skipped_done"] == len(kept) and st["ran"] == 6 - len(kept)
    assert sorted(df["frames"]) == [20, 21, 22, 23, 24, 25]
    for name, text in kept.items():  # the finished cells were not run again
        assert (out / "rows" / name).read_text() == text
    assert len(pd.read_parquet(out / "results.parquet")) == 6


def test_a_killed_executor_costs_only_that_attempt(client, tmp_path):
    """SIGKILL the executor process under a running cell (as the OOM killer would): Dask
    runs the task again with a fresh executor and every cell completes."""
    import threading

    # three repeats of ~0.3 s: the kill lands inside the cell, not after its rows were
    # sent (with one 0.2 s run the kill sometimes came after them, and no retry was due)
    path = write_study(tmp_path, axes={"frames": [60, 61, 62, 63]},
                       base=base_config(mesh="icosphere:4"), warmup="none", repeats=3)
    pids = client.run(os.getpid)
    killed: list[int] = []

    def executing(dask_worker):
        return [str(ts.key) for ts in dask_worker.state.executing]

    def kill_one() -> None:
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            for addr, keys in client.run(executing).items():
                kids = [k for k in psutil.Process(pids[addr]).children()
                        if "polarinterp.study.executor" in " ".join(k.cmdline())]
                if keys and kids:
                    time.sleep(0.1)  # inside the cell's runs
                    kids[0].kill()
                    killed.extend([int(keys[0].split("-")[2]), kids[0].pid])
                    return
            time.sleep(0.05)

    t = threading.Thread(target=kill_one)
    t.start()
    df = run_study(path, client, output=tmp_path / "out")
    t.join()
    assert killed, "no executor was seen running a cell"
    assert (df["cell_status"] == "ok").all()
    assert sorted(set(df["frames"])) == [60, 61, 62, 63] and len(df) == 12
    cell, dead_pid = killed
    assert not psutil.pid_exists(dead_pid) or psutil.Process(dead_pid).status() == "zombie"
    assert dead_pid not in set(df.loc[df["cell"] == cell, "pid"])  # it ran in a new executor
