"""The peak-memory estimate and the refusal when the machine cannot meet it."""

from __future__ import annotations

import pytest

from polarinterp.errors import ResourceError
from polarinterp.run.memory import (
    A_SYNC,
    available_memory,
    check_run_memory,
    estimate_run_memory,
)


def test_estimate_grows_with_frames_and_faces() -> None:
    a = estimate_run_memory(162, 320, 0, 10, 4)
    b = estimate_run_memory(162, 320, 0, 1000, 4)
    c = estimate_run_memory(2562, 5120, 0, 10, 4)
    assert a.total < b.total and a.total < c.total
    assert b.frames == pytest.approx(a.frames * 1001 / 11)
    assert (a.sync, b.sync) == (A_SYNC * 11**2, A_SYNC * 1001**2)
    # 10M frames on 80 faces (the hostile config): hundreds of GiB, refused anywhere
    assert estimate_run_memory(42, 80, 0, 10_000_000, 4).total > 100 * 2**30


def test_measured_runs_stay_below_the_estimate() -> None:
    """Rows of benchmarks/results/memory_model.md: (V, F, 2g, n, measured MiB)."""
    for V, F, g2, n, mib in [(162, 320, 0, 1000, 127.1), (2562, 5120, 0, 400, 405.4),
                             (2048, 4096, 2, 300, 276.9), (2444, 4896, 6, 200, 234.3)]:
        assert estimate_run_memory(V, F, g2, n, 2).total > mib * 2**20


def test_many_frames_of_a_tiny_mesh_count_eq_9s_dense_matrix(monkeypatch) -> None:
    monkeypatch.delenv("POLARINTERP_NO_MEMORY_CHECK", raising=False)
    # icosphere:0 (12 vertices, 20 faces), streamed: 565 and 1517 MiB peak RSS measured
    # at 4000 and 8000 frames, almost all of it the (n+1)² synchronisation matrix
    for n, mib in [(4000, 565.0), (8000, 1517.0)]:
        assert estimate_run_memory(12, 20, 0, n, 4, streamed=True).total > mib * 2**20
    # 30000 frames were an out-of-memory kill at 24 GB; now one refusal up front
    with pytest.raises(ResourceError, match=r"for eq\. 9's dense synchronisation matrix, "
                       r"which grows with the square .* use fewer frames per keyframe"):
        check_run_memory(12, 20, 0, 30_000, 4, streamed=True, available=24 * 2**30)
    # one matrix per keyframe segment; none for the linear pipeline
    three = estimate_run_memory(12, 20, 0, 30_000, 4, streamed=True, segments=[10_000] * 3)
    assert three.sync == 3 * A_SYNC * 10_001**2
    linear = estimate_run_memory(12, 20, 0, 30_000, 4, streamed=True, segments=[])
    assert linear.sync == 0 and linear.total == linear.fixed + linear.mesh + linear.frames


def test_validate_counts_eq_9_only_where_the_pipeline_has_it(tmp_path, capsys, monkeypatch):
    from polarinterp.cli import main

    monkeypatch.delenv("POLARINTERP_NO_MEMORY_CHECK", raising=False)
    cfg = tmp_path / "long.yaml"
    text = ("mesh: icosphere:1\nN: 4\nframes: 60000\npipeline: {p}\nkeyframes:\n"
            "  - design: {{method: smoothest}}\n"
            "  - design: {{method: smoothest, constraints: [{{face: 0, angle: 0.5}}]}}\n")
    cfg.write_text(text.format(p="linear"))
    assert main(["validate", str(cfg)]) == 0, capsys.readouterr().err
    cfg.write_text(text.format(p="polar"))
    assert main(["validate", str(cfg)]) == 2
    assert "dense synchronisation matrix" in capsys.readouterr().err


def test_refusal_names_estimate_and_available(monkeypatch) -> None:
    monkeypatch.delenv("POLARINTERP_NO_MEMORY_CHECK", raising=False)
    with pytest.raises(ResourceError, match=r"needs about .* GiB of memory .* but the machine "
                       r"has 1 MiB available"):
        check_run_memory(42, 80, 0, 10_000_000, 4, available=2**20)
    est = check_run_memory(42, 80, 0, 10, 4, available=2**40)
    assert est.total < 2**40
    monkeypatch.setenv("POLARINTERP_NO_MEMORY_CHECK", "1")
    check_run_memory(42, 80, 0, 10_000_000, 4, available=2**20)  # skipped on request


def test_available_memory_is_read() -> None:
    avail = available_memory()
    assert avail is None or avail > 0
