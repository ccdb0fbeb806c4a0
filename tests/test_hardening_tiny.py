"""Degenerate but valid tiny meshes: the right answer, or a refusal with a reason.

One triangle and two triangles (no interior vertex; one has no interior edge), a strip
of four triangles, and a fan around one interior vertex, through ``analyze``,
``design --smoothest``, ``design`` with indices and ``run``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from polarinterp.cli import main
from polarinterp.field import field_indices
from polarinterp.field.design import design_from_indices, design_smoothest
from polarinterp.mesh import TriMesh

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
TWO = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n"
STRIP = (
    "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv 1 1 0\nv 2 1 0\n"
    "f 1 2 4\nf 2 5 4\nf 2 3 5\nf 3 6 5\n"
)


def _fan() -> str:
    a = np.linspace(0, 2 * np.pi, 7)[:-1]
    lines = ["v 0 0 0"] + [f"v {np.cos(t):.17g} {np.sin(t):.17g} 0" for t in a]
    lines += [f"f 1 {2 + i} {2 + (i + 1) % 6}" for i in range(6)]
    return "\n".join(lines) + "\n"


MESHES = {"tri": TRI, "two": TWO, "strip": STRIP, "fan": _fan()}


@pytest.fixture(params=sorted(MESHES))
def tiny(request, tmp_path: Path) -> Path:
    p = tmp_path / f"{request.param}.obj"
    p.write_text(MESHES[request.param])
    return p


@pytest.mark.parametrize("N", [1, 4])
def test_smoothest_and_prescribed_designs_on_tiny_meshes(tiny: Path, N: int) -> None:
    mesh = TriMesh.load(tiny)
    f = design_smoothest(mesh, N)
    assert np.isfinite(f.angles).all() and f.angles.shape == (mesh.n_faces,)
    _, idx = field_indices(mesh, f)
    assert idx.index_sum == N * mesh.chi  # the index theorem holds on a disk: N·χ = N
    res = design_from_indices(mesh, N, {})
    assert res.indices.boundary.tolist() == [N]
    assert field_indices(mesh, res.field)[1].boundary.tolist() == [N]


def test_two_coplanar_triangles_smoothest_is_parallel(tmp_path: Path) -> None:
    p = tmp_path / "two.obj"
    p.write_text(TWO)
    mesh = TriMesh.load(p)
    w = design_smoothest(mesh, 4).vectors(mesh)
    # coplanar faces: the smoothest 4-RoSy has the same directions (mod π/2) in both
    angle = np.arctan2(np.linalg.norm(np.cross(w[0], w[1])), w[0] @ w[1])
    assert abs(np.sin(4 * angle)) < 1e-8


def test_cli_analyze_and_design_on_tiny_meshes(tiny: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / f"{tiny.stem}.npz"
    assert main(["design", str(tiny), "--N", "4", "--smoothest", "-o", str(out), "--quiet"]) == 0
    assert main(["analyze", str(tiny), str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["theorem_holds"] and rep["boundary_indices"] == [4]
    out2 = tmp_path / f"{tiny.stem}i.npz"
    assert main(["design", str(tiny), "--N", "4", "-o", str(out2), "--quiet"]) == 0


def test_singularity_on_a_boundary_only_mesh_is_refused(tmp_path: Path, capsys) -> None:
    p = tmp_path / "tri.obj"
    p.write_text(TRI)
    rc = main(["design", str(p), "--N", "4", "--singularity", "0:1", "-o",
               str(tmp_path / "o.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "vertex 0 lies on boundary loop 0" in err


def _config(tmp_path: Path, mesh: Path, pipeline: str) -> Path:
    cfg = tmp_path / f"{mesh.stem}-{pipeline}.yaml"
    cfg.write_text(
        f"mesh: {mesh.name}\nN: 4\nframes: 4\npipeline: {pipeline}\nkeyframes:\n"
        "  - design: {method: smoothest}\n"
        "  - design: {method: smoothest, constraints: [{face: 0, angle: 0.5}]}\n"
    )
    return cfg


@pytest.mark.parametrize("name", ["tri", "two", "strip"])
def test_polar_run_without_interior_vertex_is_refused(tmp_path: Path, name: str, capsys) -> None:
    mesh = tmp_path / f"{name}.obj"
    mesh.write_text(MESHES[name])
    cfg = _config(tmp_path, mesh, "polar")
    for argv in (["validate", str(cfg)], ["run", str(cfg), "-o", str(tmp_path / "o"), "-q"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert "the polar pipeline needs at least one interior vertex" in err
    assert not (tmp_path / "o").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mesh.name, cfg.name])


@pytest.mark.parametrize("name", ["tri", "two", "strip", "annulus"])
def test_the_python_api_refuses_them_too(tmp_path: Path, name: str) -> None:
    """Not a LinAlgError from eq. 6 (a one-ring annulus), nor empty-mean warnings."""
    from polarinterp.errors import InputError
    from polarinterp.mesh.generate import annulus
    from polarinterp.run import interpolate

    if name == "annulus":  # every vertex on one of the two loops
        m = TriMesh(*annulus(rings=1, segments=32))
        f = design_from_indices(m, 1, {}, boundary=[1, -1]).field
    else:
        path = tmp_path / f"{name}.obj"
        path.write_text(MESHES[name])
        m = TriMesh.from_file(path)
        f = design_smoothest(m, 1)
    with pytest.raises(InputError, match="the polar pipeline needs at least one interior vertex"):
        interpolate(m, f, f, 4)


def test_linear_run_and_fan_run_work_on_tiny_meshes(tmp_path: Path) -> None:
    tri = tmp_path / "tri.obj"
    tri.write_text(TRI)
    cfg = _config(tmp_path, tri, "linear")
    assert main(["run", str(cfg), "-o", str(tmp_path / "a"), "-q"]) == 0
    fan = tmp_path / "fan.obj"
    fan.write_text(_fan())
    assert main(["run", str(_config(tmp_path, fan, "polar")), "-o", str(tmp_path / "b"), "-q"]) == 0
    rep = json.loads((tmp_path / "b" / "report.json").read_text())
    assert rep["mesh"]["n_faces"] == 6
