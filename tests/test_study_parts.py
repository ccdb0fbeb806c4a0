"""Parts of the study machinery, in-process: locality, the mesh cache, the store, the summary."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest
from study_helpers import base_config, write_study

from polarinterp.errors import InputError
from polarinterp.study import load_study, run_study
from polarinterp.study.cache import MeshCache
from polarinterp.study.execute import assign_workers
from polarinterp.study.store import ResultStore, cell_complete, finalize_rows
from polarinterp.study.summary import cell_table, compare_axis


def test_assign_workers_keeps_mesh_groups_together(tmp_path):
    study = load_study(write_study(tmp_path, axes={
        "mesh": ["icosphere:1", "icosphere:2", "icosphere:3"],
        "stages.matcher": ["lp", "flow", "milp"],
    }, base=base_config(backends={"lp": "highs-milp"})))
    cells = study.cells  # 3 groups (meshes) of 3 cells
    out = assign_workers(cells, ["a", "b", "c"])
    for mesh in ("icosphere:1", "icosphere:2", "icosphere:3"):
        assert len({out[c.index] for c in cells if c.values["mesh"] == mesh}) == 1
    assert sorted(out.values()).count("a") == 3
    two = assign_workers(cells, ["a", "b"])  # fair share 5: no group is split
    assert sorted(list(two.values()).count(w) for w in "ab") == [3, 6]
    one_group = [c for c in cells if c.values["mesh"] == "icosphere:1"]
    split = assign_workers(one_group, ["a", "b", "c"])  # one group, three workers: split
    assert sorted(split.values()) == ["a", "b", "c"]


def test_mesh_cache_keys_content_and_poisson_backend():
    from polarinterp.config.resolved import ResolvedMesh
    from polarinterp.registry import get_plugin_manager

    pm = get_plugin_manager()
    direct = pm.create_backend("poisson", "scipy-direct", {})
    metis = pm.create_backend("poisson", "scipy-metis", {})
    spec = ResolvedMesh(name="icosphere", options={"subdivisions": 1})
    cache = MeshCache(2)
    m1 = cache.get(spec, pm, direct)
    assert not cache.last.hit
    _ = m1.laplacian_factor
    assert cache.get(spec, pm, direct) is m1 and cache.last.hit
    assert cache.last.cached_objects > 0
    m2 = cache.get(spec, pm, metis)  # another Poisson backend: another prepared mesh
    assert m2 is not m1 and not cache.last.hit
    m3 = cache.get(ResolvedMesh(name="icosphere", options={"subdivisions": 2}), pm, direct)
    assert not cache.last.hit and len(cache) == 2  # least recently used (m1) dropped
    assert cache.get(spec, pm, direct) is not m1 and m3 is not None
    off = MeshCache(0)
    a, b = off.get(spec, pm, direct), off.get(spec, pm, direct)
    assert a is not b and off.misses == 2 and len(off) == 0
    assert m3.factors.retain and not a.factors.retain


def test_cached_mesh_keeps_the_factors_a_run_releases():
    """A study's cached mesh: the second cell on it builds no factor again."""
    from polarinterp.config.load import parse_config
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run import run_config

    pm = get_plugin_manager()
    cache = MeshCache(1)
    cfg = base_config(keyframes=[{"design": {"method": "smoothest"}},
                                 base_config()["keyframes"][1]])  # fmt: skip
    cfg["backends"] = {"geodesic": "heat-native"}

    def builds(res):
        return {f["name"]: (f["builds"], f["state"]) for f in res.memory["factors"]["factors"]}

    first = run_config(parse_config(cfg), pm=pm, mesh_factory=cache.get, keep_frames=False)
    second = run_config(parse_config(cfg), pm=pm, mesh_factory=cache.get, keep_frames=False)
    once, twice = builds(first), builds(second)
    assert any(k.startswith("geodesic") for k in once)
    assert any(k.startswith("design.") for k in once)
    assert twice == once and all(state == "resident" for _, state in once.values())
    assert all(n == 1 for n, _ in twice.values())
    fresh = run_config(parse_config(cfg), pm=pm, keep_frames=False)  # no cache: released
    assert any(state == "released" for _, state in builds(fresh).values())


def test_store_rules_and_lock(tmp_path):
    rows = finalize_rows([{"status": "ok", "timed": False}, {"status": "ok", "timed": True},
                          {"status": "timeout", "timed": True}])
    assert {r["cell_status"] for r in rows} == {"timeout"}
    assert cell_complete(rows, 3, retry_failed=False)
    assert not cell_complete(rows, 3, retry_failed=True)
    assert not cell_complete(finalize_rows([{"status": "ok", "timed": True}]), 2, False)
    study = load_study(write_study(tmp_path, axes={"N": [4]}))
    first = ResultStore(study, tmp_path / "out")
    first.open(None)
    with pytest.raises(InputError, match="another study is running"):
        ResultStore(study, tmp_path / "out").open(None)
    first.close()
    ResultStore(study, tmp_path / "out").open(None)


def test_sync_keep_outputs_failure_and_retry(tmp_path):
    bad = [{"design": {"method": "prescribed", "singularities": [{"vertex": 999, "index": 1}]}},
           base_config()["keyframes"][1]]
    path = write_study(tmp_path, keep_outputs=True, repeats=2, axes={
        "keyframes": {"values": [base_config()["keyframes"], bad], "labels": ["ok", "bad"]}})
    out = tmp_path / "out"
    df = run_study(path, output=out, sync=True)
    study = load_study(path)
    ok, failed = study.cells
    assert (df[df["cell"] == 0]["status"] == "ok").all()
    assert df[df["cell"] == 1].iloc[0]["error_type"] == "InputError"
    kept = out / "cells" / ok.fingerprint
    assert sorted(p.name for p in kept.iterdir()) == [
        "config.yaml", "field.npz", "report.json", "singularities.json"]
    assert json.loads((kept / "report.json").read_text())["fingerprint"] == ok.fingerprint
    assert not (out / "cells" / failed.fingerprint).exists()
    cells = json.loads((out / "cells.json").read_text())
    assert [c["fingerprint"] for c in cells] == [ok.fingerprint, failed.fingerprint]
    assert "`keyframes` (cases)" in (out / "summary.md").read_text()
    again = run_study(path, output=out, sync=True, retry_failed=True)
    assert again.attrs["study"]["ran"] == 1 and again.attrs["study"]["skipped_done"] == 1
    assert len(again) == len(df)  # the failed cell's rows were replaced, not added


def test_summary_pairs_cells_with_the_reference(tmp_path):
    study = load_study(write_study(tmp_path, axes={
        "stages.matcher": ["lp", "flow"], "mesh": ["icosphere:1", "icosphere:2"]}))
    rows = []
    times = {("lp", "icosphere:1"): 1.0, ("flow", "icosphere:1"): 0.5,
             ("lp", "icosphere:2"): 4.0, ("flow", "icosphere:2"): 1.0}
    for c in study.cells:
        t = times[(c.values["stages.matcher"], c.values["mesh"])]
        flow2 = c.values == {"stages.matcher": "flow", "mesh": "icosphere:2"}
        rows.append({"fingerprint": c.fingerprint, "cell": c.index, **c.values, "repeat": 0,
                     "timed": True, "status": "ok", "cell_status": "ok", "phase": "warm",
                     "seconds.pipeline": t, "seconds.total": t + 1, "n_faces": 80,
                     "peak_rss_mib": 1.0, "mesh_cache": "hit", "singularities_match": True,
                     "index_theorem": True, "n_mismatched_frames": 0, "keyframe_error": 0.0,
                     "mean_angle_change": 0.1 * (1.05 if flow2 else 1.0),
                     "max_angle_change": 0.5})
    table = cell_table(study, pd.DataFrame(rows))
    out, ref = compare_axis(study, table, "stages.matcher")
    assert ref == "lp"
    flow = next(r for r in out if r["label"] == "flow")
    assert flow["speedup"] == pytest.approx(math.sqrt(2.0 * 4.0))  # geometric mean
    assert flow["pairs"] == 2 and not flow["keeps"]  # 5 % smoother-change loss on one mesh
    assert flow["why"] == "mean angle change +5 %"  # the summary's cell says what was lost
    assert next(r for r in out if r["label"] == "lp")["keeps"]
    from polarinterp.study.summary import _axis_section

    text = "\n".join(_axis_section(study, table, "stages.matcher"))
    assert "| no: mean angle change +5 % |" in text
    # a choice slower than the reference is never "the fastest" (the reference counts 1×)
    slow = table.copy()
    slow.loc[slow["stages.matcher"] == "flow", "mean_angle_change"] = 0.1
    slow.loc[slow["stages.matcher"] == "flow", "time"] *= 10.0
    text = "\n".join(_axis_section(study, slow, "stages.matcher"))
    assert "Fastest choice keeping every quality metric: **`lp`**." in text


def test_cell_runs_do_not_carry_the_last_runs_mesh(monkeypatch):
    """A run's mesh (and its factorisations) sits in reference cycles; the cell runner
    collects it before the next run, so no run's time or peak RSS includes the last one's."""
    import gc
    import weakref

    from polarinterp.config import resolve
    from polarinterp.config.load import parse_config
    from polarinterp.study.cell import CellJob, CellRunner

    runner = CellRunner(cache_meshes=0)
    meshes: list[weakref.ref] = []
    build = runner.cache.get

    def spy(*args, **kwargs):
        mesh = build(*args, **kwargs)
        meshes.append(weakref.ref(mesh))
        return mesh

    monkeypatch.setattr(runner.cache, "get", spy)
    cfg = base_config()
    fingerprint = resolve(parse_config(cfg), runner.pm).fingerprint()
    job = CellJob(study="s", index=0, fingerprint=fingerprint, config=cfg, values={},
                  group="g", repeats=2, warmup="none", cache_meshes=0)  # fmt: skip
    rows: list = []
    gc.disable()  # only the runner's own collection may free them
    try:
        runner.run(job, lambda kind, value: rows.append((kind, value)))
        alive = [ref() is not None for ref in meshes]
    finally:
        gc.enable()
    assert [k for k, _ in rows] == ["row", "row"] and all(v["status"] == "ok" for _, v in rows)
    assert len(meshes) == 2 and not alive[0]  # the first run's mesh: freed before the second


def test_a_study_writes_only_into_its_own_or_a_new_directory(tmp_path):
    study = load_study(write_study(tmp_path, axes={"N": [4]}))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "results.csv").write_text("precious")
    (mine / "thesis.tex").write_text("precious")
    with pytest.raises(InputError, match=r"mine: not a study's results directory \(it holds "
                                         r"thesis.tex\)"):  # fmt: skip
        ResultStore(study, mine).load()
    assert (mine / "results.csv").read_text() == "precious" and not (mine / ".lock").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    ResultStore(study, empty).load()  # an empty directory is fine


@pytest.mark.parametrize("text", ["[]", "null", '{"rows": 5}', '{"rows": [1, 2]}',
                                  '{"rows": [{"status": "ok", "timed": true}]}',
                                  "[" * 100_000 + "]" * 100_000, "1" * 5000])
def test_a_malformed_rows_file_makes_its_cell_run_again(tmp_path, text):
    """Not a list of this cell's rows (hand-edited, truncated to another shape): the cell
    runs again and replaces the file; nothing raises."""
    path = write_study(tmp_path, axes={"N": [4]}, repeats=1)
    out = tmp_path / "out"
    run_study(path, output=out, sync=True)
    (cell,) = load_study(path).cells
    (out / "rows" / f"{cell.fingerprint}.json").write_text(text)
    df = run_study(path, output=out, sync=True)
    assert df.attrs["study"]["ran"] == 1 and (df["status"] == "ok").all()
    data = json.loads((out / "rows" / f"{cell.fingerprint}.json").read_text())
    assert data["rows"][0]["fingerprint"] == cell.fingerprint


@pytest.mark.parametrize("edit", [
    lambda r: {"status": "ok", "fingerprint": r["fingerprint"], "timed": True},
    lambda r: {**r, "seconds.pipeline": "abc"},
    lambda r: {**r, "n_faces": None},
    lambda r: {**r, "timed": 1},
])  # fmt: skip
def test_a_rows_file_of_this_cells_rows_missing_their_columns_runs_again(tmp_path, edit):
    """Rows that name the cell but lost what the summary reads (hand-edited): the summary
    crashed (NaN to integer, 'abc' to numeric) after rewriting the tables; now the cell
    runs again."""
    path = write_study(tmp_path, axes={"N": [4]}, repeats=1)
    out = tmp_path / "out"
    run_study(path, output=out, sync=True)
    (cell,) = load_study(path).cells
    rows_file = out / "rows" / f"{cell.fingerprint}.json"
    data = json.loads(rows_file.read_text())
    data["rows"] = [edit(r) for r in data["rows"]]
    rows_file.write_text(json.dumps(data))
    df = run_study(path, output=out, sync=True)
    assert df.attrs["study"]["ran"] == 1 and (df["status"] == "ok").all()


def test_a_results_directory_whose_parent_is_missing_is_refused(tmp_path):
    from polarinterp.errors import OutputError

    path = write_study(tmp_path, axes={"N": [4]}, repeats=1)
    with pytest.raises(OutputError, match=r"cannot write, directory .*nope does not exist"):
        run_study(path, output=tmp_path / "nope" / "deeper", sync=True)
    assert not (tmp_path / "nope").exists()  # as run and render refuse it


def test_repeats_are_bounded(tmp_path):
    from polarinterp.config import ConfigValidationError
    from polarinterp.study.model import MAX_REPEATS

    with pytest.raises(ConfigValidationError, match=rf"repeats: input should be less than or "
                                                    rf"equal to {MAX_REPEATS}"):  # fmt: skip
        load_study(write_study(tmp_path, repeats=10**12))


@pytest.mark.parametrize("address", ["notanaddress", "", "tcp://[::1", "tcp://host",
                                     "http://127.0.0.1:8787", "tcp://127.0.0.1:99999",
                                     "127.0.0.1:0"])  # the last two: 30 s to a timeout
def test_a_scheduler_address_that_is_none_is_refused_at_once(address):
    from polarinterp.study.execute import open_client

    with pytest.raises(InputError, match="is not a scheduler address"):
        open_client(address, None)


@pytest.mark.parametrize(("kw", "match"), [
    ({"workers": -1}, "workers must be an integer >= 1, got -1"),
    ({"workers": 0}, "workers must be an integer >= 1, got 0"),
    ({"workers": 2.5}, "workers must be an integer >= 1"),
    ({"sync": True, "scheduler": "tcp://127.0.0.1:8786"}, "sync=True runs every cell"),
    ({"sync": True, "workers": 2}, "sync=True runs every cell"),
])  # fmt: skip
def test_run_study_refuses_contradicting_arguments(tmp_path, kw, match):
    with pytest.raises(InputError, match=match):
        run_study(write_study(tmp_path, axes={"N": [4]}), output=tmp_path / "o", **kw)
    assert not (tmp_path / "o").exists()


def test_a_cell_that_timed_out_after_a_run_keeps_its_message_and_no_median(tmp_path):
    import pandas as pd

    from polarinterp.study.summary import TIME, cell_table

    study = load_study(write_study(tmp_path, axes={"N": [4]}))
    (cell,) = study.cells
    base = {"fingerprint": cell.fingerprint, "phase": "warm", "n_faces": 80,
            "seconds.total": 3.0, TIME: 2.98, "peak_rss_mib": 100.0,
            "singularities_match": True, "index_theorem": True}  # fmt: skip
    rows = finalize_rows([
        {**base, "status": "ok", "timed": True},
        {**base, "status": "timeout", "timed": True, "error_type": "CellTimeoutError",
         "error_message": "the cell ran longer than timeout_s = 6 s"},
    ])  # fmt: skip
    (rec,) = cell_table(study, pd.DataFrame(rows)).to_dict("records")
    assert rec["status"] == "timeout"
    assert rec["error"] == "CellTimeoutError: the cell ran longer than timeout_s = 6 s"
    assert math.isnan(rec["time"]) and math.isnan(rec["total"])  # no median of a partial cell


def test_resuming_into_another_studys_directory_says_so(tmp_path):
    import warnings

    import yaml

    from polarinterp.errors import PolarInterpWarning

    def named(file: str, study_name: str, **kw):
        path = write_study(tmp_path, file, **kw)
        data = yaml.safe_load(path.read_text())
        path.write_text(yaml.safe_dump({"name": study_name, **data}, sort_keys=False))
        return path

    out = tmp_path / "out"
    first = named("a.yaml", "first", axes={"N": [4]}, repeats=1)
    run_study(first, output=out, sync=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PolarInterpWarning)  # the same study resumed: no note
        again = run_study(first, output=out, sync=True)
    assert again.attrs["study"]["skipped_done"] == 1
    second = named("b.yaml", "second", axes={"frames": [2]}, repeats=1)
    with pytest.warns(PolarInterpWarning, match=r"it held another study \(1 cells, none of this "
                                                r"one's\)"):  # fmt: skip
        run_study(second, output=out, sync=True)


def test_a_local_cluster_of_far_more_workers_than_cores_is_refused():
    import os

    from polarinterp.study.execute import open_client

    too_many = 4 * (os.cpu_count() or 1) + 1
    with pytest.raises(InputError, match=rf"{too_many} workers on \d+ cores: a local cluster "
                                         r"takes at most"):  # fmt: skip
        open_client(None, too_many)


def test_a_server_that_never_answers_is_named_within_the_timeout(monkeypatch):
    """A port that accepts connections and says nothing (an HTTP server, a dashboard): one
    line after the handshake timeout, not a hang."""
    import socket
    import time

    from polarinterp.study import execute

    monkeypatch.setattr(execute, "CONNECT_TIMEOUT", 2.0)
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen(8)
        port = srv.getsockname()[1]
        t0 = time.perf_counter()
        with pytest.raises(InputError, match=rf"tcp://127.0.0.1:{port} did not answer as a Dask "
                                             r"scheduler within 2 s"):  # fmt: skip
            execute.open_client(f"tcp://127.0.0.1:{port}", None)
        assert time.perf_counter() - t0 < 20


def _raised(exc: BaseException) -> BaseException:
    try:
        raise exc
    except BaseException as err:
        return err


def test_a_failed_cells_detail_is_the_plugins_traceback() -> None:
    """A plugin's exception named by polarinterp's error (its cause): the row shows the
    plugin's frames, and the message points at error_detail, not at an environment
    variable a study's workers never read."""
    from polarinterp.errors import PluginError, SolverError
    from polarinterp.run.contracts import stage_failure
    from polarinterp.study.rows import failure_row

    def plugin_code() -> None:
        raise KeyError("config_path")

    try:
        plugin_code()
    except KeyError as cause:
        err = _raised(stage_failure("synchronizer 'x' (polarinterp-x 0.1)", False, cause))
    assert isinstance(err, PluginError) and err.__cause__ is not None
    row = failure_row(err)
    assert row["error_type"] == "PluginError"
    assert row["error_message"].endswith("(a bug of that plugin; error_detail shows where)")
    assert "in plugin_code" in row["error_detail"] and "KeyError: 'config_path'" in row[
        "error_detail"]  # fmt: skip
    assert "error_detail" not in failure_row(_raised(SolverError("infeasible")))  # ours: no frames
    row = failure_row(_raised(ZeroDivisionError("x")))  # not ours: its own frames
    assert "ZeroDivisionError: x" in row["error_detail"]


def test_a_runs_row_names_the_third_party_plugins_it_used() -> None:
    from typing import ClassVar

    import numpy as np

    from polarinterp import hookimpl
    from polarinterp.config.load import parse_config
    from polarinterp.records import Provider
    from polarinterp.registry import get_plugin_manager
    from polarinterp.run import build_report, run_config
    from polarinterp.stages import MagnitudeInterpolator, MagnitudeSequence
    from polarinterp.study.rows import run_row

    class Ones(MagnitudeInterpolator):
        name: ClassVar[str] = "ones"

        def interpolate(self, mesh, problem):
            return MagnitudeSequence(np.ones((len(problem.times), mesh.n_faces)))

    class Plugin:
        @hookimpl
        def polarinterp_register_stages(self):
            yield Ones.record()

    pm = get_plugin_manager(autoload=False)
    pm.register_plugin(Plugin(), name="ones", provider=Provider(
        plugin="ones", distribution="polarinterp-ones", version="0.2", entry_point="ones = x"))
    design = {"design": {"method": "smoothest"}}
    data = {"mesh": "icosphere:1", "N": 4, "frames": 2, "keyframes": [design] * 2}
    for stages, want in (({}, ""), ({"magnitude_interpolator": "ones"}, "polarinterp-ones 0.2")):
        cfg = parse_config(dict(data, stages=stages), source="t")
        row = run_row(build_report(run_config(cfg, pm=pm, baseline=False)))
        assert row["plugins"] == want


def test_a_choice_is_judged_by_its_worst_pair_and_ties_between_optimal_plans_are_said(tmp_path):
    """The summary named the first losing pair's excess (+3 %) when another lost +4.8 %,
    and called an equally optimal matching (the same objective, a tie broken otherwise)
    a quality loss without a word."""
    study = load_study(write_study(tmp_path, axes={
        "stages.matcher": ["lp", "flow"], "mesh": ["icosphere:1", "icosphere:2"]}))
    rows = []
    for c in study.cells:
        flow = c.values["stages.matcher"] == "flow"
        ico2 = c.values["mesh"] == "icosphere:2"
        rows.append({"fingerprint": c.fingerprint, "cell": c.index, **c.values, "repeat": 0,
                     "timed": True, "status": "ok", "cell_status": "ok", "phase": "warm",
                     "seconds.pipeline": 1.0, "seconds.total": 2.0, "n_faces": 80,
                     "peak_rss_mib": 1.0,
                     "singularities_match": True, "index_theorem": True,
                     "n_mismatched_frames": 0, "keyframe_error": 0.0,
                     "mean_angle_change": 0.1 * ((1.08 if ico2 else 1.03) if flow else 1.0),
                     "max_angle_change": 0.5, "matcher.objective": 11.25})  # fmt: skip
    table = cell_table(study, pd.DataFrame(rows))
    flow = next(r for r in compare_axis(study, table, "stages.matcher")[0]
                if r["label"] == "flow")  # fmt: skip
    assert flow["why"] == ("mean angle change +8 % (the same matching objective: a tie "
                           "between optimal plans)")
    table.loc[table["stages.matcher"] == "flow", "matcher.objective"] = 12.0
    flow = next(r for r in compare_axis(study, table, "stages.matcher")[0]
                if r["label"] == "flow")  # fmt: skip
    assert flow["why"] == "mean angle change +8 %"


def test_the_error_columns_are_there_when_nothing_failed(tmp_path):
    """df['error_type'] raised KeyError on a study without failures (the columns table
    lists them)."""
    path = write_study(tmp_path, axes={"N": [4]}, repeats=1)
    out = tmp_path / "out"
    df = run_study(path, output=out, sync=True)
    assert (df["status"] == "ok").all()
    for col in ("error_type", "error_message", "error_detail"):
        assert col in df and df[col].isna().all()
        assert col in pd.read_parquet(out / "results.parquet")


def test_the_summary_line_of_a_study_with_nothing_left_to_run() -> None:
    """It said 'ran 0 in 0.0 s on 1 worker(s)' with --workers 2 (no cluster started)."""
    from polarinterp.cli.study import _line

    stats = {"name": "s", "cells": 8, "status": {"ok": 8}, "skipped_done": 8, "ran": 0,
             "workers": 1, "wall_s": 0.0}  # fmt: skip
    line = _line(stats, "out")
    assert "nothing left to run (--rerun runs every cell)" in line and "worker" not in line
    line = _line({**stats, "ran": 3, "workers": 2, "skipped_done": 5}, "out")
    assert "ran 3 in 0.0 s on 2 worker(s)" in line
