"""BLAS / OpenMP threads: pinned to one for the numerical commands unless the user sets them."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from polarinterp.threads import BLAS_VARIABLES, PINNED_THREADS, blas_threads, pin_threads


def test_pin_sets_every_variable_when_none_is_set():
    env: dict[str, str] = {"PATH": "/bin"}
    assert pin_threads(env) is True
    assert {k: env[k] for k in PINNED_THREADS} == PINNED_THREADS
    assert blas_threads(env) == "1"


@pytest.mark.parametrize("var", BLAS_VARIABLES)
def test_pin_keeps_a_users_setting(var):
    env = {var: "3"}
    assert pin_threads(env) is False
    assert env == {var: "3"}


def test_a_numexpr_setting_alone_does_not_unpin_blas():
    env = {"NUMEXPR_NUM_THREADS": "4"}
    assert pin_threads(env) is True
    assert env["NUMEXPR_NUM_THREADS"] == "4" and env["OPENBLAS_NUM_THREADS"] == "1"


def test_blas_threads_follows_openblas_order():
    assert blas_threads({"OMP_NUM_THREADS": "4", "OPENBLAS_NUM_THREADS": "2"}) == "2"
    assert blas_threads({"OMP_NUM_THREADS": "4"}) == "4"
    assert blas_threads({}) is None


@pytest.mark.parametrize(("given", "expected"), [(None, "1"), ("2", "2")])
def test_run_pins_blas_unless_set(tmp_path, given, expected):
    if given is not None and len(os.sched_getaffinity(0)) < int(given):
        pytest.skip(f"OpenBLAS caps its threads at the {len(os.sched_getaffinity(0))} CPU(s) here")
    ours = set(PINNED_THREADS) | set(BLAS_VARIABLES)
    env = {k: v for k, v in os.environ.items() if k not in ours}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    code = (
        "import sys, json\n"
        "from polarinterp.cli import main\n"
        "rc = main()\n"
        "from threadpoolctl import threadpool_info\n"
        "blas = [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']\n"
        "print(json.dumps(blas))\n"
        "sys.exit(rc)\n"
    )
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-c", code, "run", "--example", "-o", str(out)],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["blas_threads"] == expected
    counts = json.loads(proc.stdout.strip().splitlines()[-1])
    assert counts and all(c == int(expected) for c in counts)
