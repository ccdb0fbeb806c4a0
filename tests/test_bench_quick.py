"""Smoke test of ``benchmarks/fig16.py``: one tiny case in-process (no timing assertions)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _load_fig16():
    """The benchmark modules (``cases``, ``harness``, ``fig16``) as one namespace."""
    import types

    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))  # the scripts import their siblings
    mods = {}
    for name in ("cases", "harness", "fig16"):
        spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # dataclasses look their module up
        spec.loader.exec_module(mod)
        mods[name] = mod
    ns = types.SimpleNamespace()
    for mod in mods.values():
        ns.__dict__.update({k: v for k, v in vars(mod).items() if not k.startswith("__")})
    return ns


def test_fig16_tiny_case_runs():
    fig16 = _load_fig16()
    spec = fig16.CaseSpec("tiny", "icosphere:2", 1, {"auto": [(2, 1)]}, {"auto": [(2, 1)]})
    case = fig16.make_case(spec, "fast", 2)
    res = fig16.run_once(case)
    assert set(fig16.OUR_COLUMNS) <= set(res["cols"])
    assert all(v >= -1e-6 for v in res["cols"].values())
    assert res["total"] > 0
    seg = res["segments"][0]
    assert seg.angles.shape == (3, case.F.shape[0])
    q = fig16.check_result(case, res)
    assert q["singular_vertices_0"] == 2 and q["singular_vertices_n"] == 2


def _fig16_case(fig16, name):
    cases = {c.name: c for c in fig16.shared_cases()}
    if name not in cases:
        pytest.skip(f"{name} of Fig. 16 needs ../shared/meshes (absent)")
    return cases[name]


def test_fig16_moomoo_needs_legalization_and_gets_every_frame(tmp_path):
    """Fig. 16's moomoo case (fast choices, n = 50): a singular vertex whose one-ring puts
    more than π/4 on one edge. Without legalisation principal matching sees other
    singularities in some frames; with it (the default) every frame matches."""
    import yaml

    fig16 = _load_fig16()
    spec = _fig16_case(fig16, "moomoo")
    fast = fig16.CONFIGS["fast"]
    data = yaml.safe_load(fast.read_text())
    data["stages"]["detail_interpolator"] = {"name": "closed", "options": {"legalize": False}}
    off = tmp_path / "fast-no-legalize.yaml"
    off.write_text(yaml.safe_dump(data))
    case = fig16.make_case(spec, "fast", 50)
    q_on = fig16.check_result(case, res := fig16.run_once(case))
    legal = res["segments"][0].statuses["detail_interpolator"]["legalization"]
    case_off = fig16.make_case(spec, off, 50, keyframes=case.keyframes, arrays=(case.V, case.F))
    q_off = fig16.check_result(case_off, fig16.run_once(case_off))
    assert q_off["mismatched_frames"] > 0
    assert q_on["singularities_match"], q_on
    assert legal["corrected_frames"] and not legal["failed_frames"]



@pytest.mark.parametrize("name", ["beetle", "duck", "moomoo", "chinese_lion"])
def test_fig16_designed_keyframes_verify(name):
    """The Fig. 16 keyframes the plain design could not realise (kept unverified before)
    are designed with a legal correction and carry exactly their recipe's singularities."""
    from polarinterp.field import field_indices
    from polarinterp.field.realisable import forced_indices
    from polarinterp.mesh import TriMesh

    fig16 = _load_fig16()
    spec = _fig16_case(fig16, name)
    mesh = TriMesh.load(spec.mesh)
    keys = fig16.make_keyframes(mesh, spec)
    forced = forced_indices(mesh, spec.N)
    assert "refused" not in spec.note and "unverified" not in spec.note
    assert "corrected," in spec.note or forced  # what the plain design lacked
    for recipe, key in zip([spec.key0, spec.key1], keys, strict=True):
        if "auto" not in recipe:
            continue
        _, idx = field_indices(mesh, key)
        want = sorted([i for c, i in recipe["auto"] for _ in range(c)])
        for i in forced.values():  # a forced cone takes the place of one auto singularity
            if i in want:
                want.remove(i)
        got = sorted(s["index"] for s in idx.singularities() if s["vertex"] not in forced)
        assert got == want
        assert all(idx.vertex[v] == i for v, i in forced.items())
        assert idx.theorem_holds


def test_fig16_study_renders_from_the_results_table(tmp_path):
    """The Fig. 16 path on a built-in mesh: keyframes designed once into .npz, the cells
    of ``studies/fig16.yaml``'s shape run as a study, fig16.md rendered from its table."""
    import types

    import yaml

    from polarinterp.study import StudyModel, parse_study, run_study

    fig16 = _load_fig16()
    spec = fig16.CaseSpec("tiny", "icosphere:2", 4, {"auto": [(8, 1)]}, {"smoothest": True})
    notes = fig16.prepare_keyframes([spec], tmp_path / "keys")
    again = fig16.prepare_keyframes([spec], tmp_path / "keys")  # cached: not redesigned
    assert notes == again and (tmp_path / "keys" / "tiny-k1.npz").is_file()
    data = yaml.safe_load(fig16.STUDY.read_text())
    axes = dict(data["axes"])
    axes["mesh"] = {"values": ["icosphere:2"], "labels": ["sphere"]}
    axes["N"] = {"values": [4]}
    keys = [{"npz": str(tmp_path / "keys" / f"tiny-k{i}.npz")} for i in (0, 1)]
    axes["keyframes"] = {"values": [keys], "labels": ["sphere"]}
    model = StudyModel.model_validate({**data, "axes": axes})
    model = fig16.restrict(model, ["sphere"], ["fast"], 3, 1)
    study = parse_study(model, source=str(fig16.STUDY), base_dir=fig16.STUDY.parent)
    assert len(study.cells) == 1 and study.model.cache_meshes == 0
    df = run_study(study, output=tmp_path / "out", sync=True)
    assert (df["phase"] == "cold").all()  # every run prepared its own mesh
    parts = {"factor_vertex": 0.002, "solve_vertex": 0.001, "factor_face": 0.004,
             "solve_face": 0.001, "operators": 0.002, "total": 0.01}  # fmt: skip
    floor_rows = [{
        "name": "sphere", "V": 162, "floor": 0.01, "run": 0.03, "ratio": 3.0,
        "largest": "detail_interpolator", "share": 0.4, "beyond_floor": 0.2, "parts": parts,
        "stages": {}, "load": (1.0, 1.5),
    }]  # fmt: skip
    args = types.SimpleNamespace(
        quick=True, n=3, repeats=1, workers=1, notes=None, floor_rows=floor_rows
    )
    md = fig16.render(df, {"sphere": "8 × +1/4 → smoothest"}, args)
    row = next(line for line in md.splitlines() if line.startswith("| sphere | 642 | 162 |"))
    assert row.count("/") >= 16 and "## `configs/fast.yaml` stage choices" in md
    assert row.endswith("| 0.010 | 3.00× |")  # the floor and ours ÷ floor columns
    assert "| sphere | 3.00× | **no** | detail_interpolator (40 %; 20 %) | yes |" in md
    assert "| sphere | 162 | 0.010 | 0.002 | 0.001 | 0.004 | 0.001 | 0.030 | 3.00× |" in md
    geo = df["matching_problem.seconds"].iloc[-1]
    assert 0 < geo < df["seconds.pipeline"].iloc[-1]


def test_fig16_largest_stage_net_of_the_floor_work():
    """The "largest stage ≤ 35 % unless it is the floor's own work" rule of fig16.md."""
    fig16 = _load_fig16()
    parts = {"factor_vertex": 0.2, "solve_vertex": 0.1, "factor_face": 0.3, "solve_face": 0.1}
    stages = {"preprocessor": 0.25, "detail_interpolator": 0.5, "splatter": 0.3}
    big, share, net = fig16.largest_stage(stages, parts, 1.0)
    assert big == "detail_interpolator" and share == 0.5
    assert net == pytest.approx(0.1)  # 0.5 minus the face Laplacian's 0.4
    big, share, net = fig16.largest_stage({"splatter": 0.4, "preprocessor": 0.3}, parts, 1.0)
    assert big == "splatter" and share == net == 0.4  # no floor work in the splatter
