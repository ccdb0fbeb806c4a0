"""Magnitudes: validated up front, the LP scale-invariant, numpy warnings never leak."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from polarinterp.backends.lp_highs import HighsSimplex

from polarinterp.backend_kinds.lp import signed_transport_lp
from polarinterp.cli import main
from polarinterp.io.mesh_io import save_mesh
from polarinterp.mesh.generate import builtin_mesh
from polarinterp.testing.problems import transport_case


def _lines(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln]


@pytest.fixture
def scaled(tmp_path: Path):
    def make(scale: float, name: str = "icosphere:2") -> Path:
        V, F = builtin_mesh(name)
        p = tmp_path / f"m{scale:g}.obj"
        save_mesh(p, V * scale, F)
        return p

    return make


@pytest.mark.parametrize(
    ("scale", "pattern"),
    [
        (1e300, r"coordinate of magnitude 8.51e\+299, beyond 1e\+50"),
        (1e150, r"beyond 1e\+50"),
        (1e-100, r"bounding-box diagonal is 3.46e-100, below 1e-50"),
        (1e-200, r"bounding-box diagonal is 3.46e-200, below 1e-50"),
    ],
)
def test_out_of_range_coordinates_are_one_line(scaled, tmp_path, capsys, scale, pattern):
    mesh = scaled(scale)
    rc = main(["design", str(mesh), "--N", "4", "--smoothest", "-o", str(tmp_path / "f.npz")])
    lines = _lines(capsys)
    assert rc == 2 and len(lines) == 1, lines  # no RuntimeWarning lines before it
    assert lines[0].startswith("polarinterp: error: ")
    assert re.search(pattern, lines[0]), lines


@pytest.mark.parametrize("scale", [1e-30, 1e12, 1e20])
def test_runs_are_scale_invariant(scaled, tmp_path, capsys, scale) -> None:
    """Squared geodesic costs of 1e40 or 1e-60 no longer break (or blind) the LP."""
    mesh = scaled(scale)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        f"mesh: {mesh.name}\nN: 4\nframes: 4\nkeyframes:\n"
        "  - design: {method: smoothest}\n"
        "  - design: {method: smoothest, constraints: [{face: 0, angle: 0.5}]}\n"
    )
    assert main(["run", str(cfg), "-o", str(tmp_path / "o"), "-q"]) == 0, _lines(capsys)
    assert _lines(capsys) == []


def test_lp_cost_scaling_keeps_the_minimiser() -> None:
    case = transport_case(seed=1)
    prob, _, _ = signed_transport_lp(case.D2, case.q0, case.q1)
    ref = HighsSimplex().solve_problem(prob)
    for s in (1e-60, 1e30):
        big = signed_transport_lp(case.D2 * s, case.q0, case.q1)[0]
        got = HighsSimplex().solve_problem(big)
        assert str(got.status) == "optimal"
        np.testing.assert_allclose(got.x, ref.x, atol=1e-9)
        assert got.objective == pytest.approx(ref.objective * s, rel=1e-9)


def test_align_and_field_magnitudes(tmp_path: Path, capsys) -> None:
    out = tmp_path / "f.npz"
    assert main(["design", "icosphere:2", "--N", "4", "--smoothest", "--align", "0:1e308",
                 "-o", str(out)]) == 2
    assert len(_lines(capsys)) == 1
    V, F = builtin_mesh("icosphere:1")
    from polarinterp.mesh import TriMesh

    mesh = TriMesh(V, F)
    vec = np.cross(mesh.face_normals, [0.3, 0.5, 0.7]) * 1e308 / 2
    np.savez(tmp_path / "h.npz", N=np.array(1), vectors=vec)
    assert main(["analyze", "icosphere:1", str(tmp_path / "h.npz")]) == 2
    lines = _lines(capsys)
    assert len(lines) == 1 and "beyond 1e+100" in lines[0]


def test_numpy_floating_point_failures_become_one_typed_line(monkeypatch, capsys) -> None:
    import polarinterp.cli.analyze as analyze_cli

    def overflow(mesh_spec: str, field_path: str, frame: int | None = None) -> dict:
        return {"x": float(np.float64(1e308) * 10)}

    monkeypatch.setattr(analyze_cli, "analyze", overflow)
    assert main(["analyze", "icosphere:1", "f.npz"]) == 2
    lines = _lines(capsys)
    assert len(lines) == 1
    assert lines[0].startswith("polarinterp: error: floating-point failure in the numerics")
