"""Run configs: schema, loading, resolution against the registry, error reporting."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from conftest import skip_if_config_needs_shared

from polarinterp.config import (
    BackendsConfig,
    ConfigValidationError,
    ResolvedConfig,
    RunConfig,
    StagesConfig,
    load_config,
    parse_config,
    resolve,
)
from polarinterp.records import BACKEND_KINDS, STAGE_KINDS
from polarinterp.registry import get_plugin_manager
from polarinterp.run import assemble
from polarinterp.stages import STAGE_INTERFACES
from polarinterp.testing.doubles import MISSING_MODULE, DoublesPlugin

pytest.importorskip("polarinterp.backends")

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "configs").glob("*.yaml"))

BASE = {
    "mesh": "icosphere",
    "N": 4,
    "frames": 6,
    "keyframes": [
        {"design": {"method": "smoothest"}},
        {"design": {"method": "prescribed", "singularities": [{"vertex": 3, "index": 1}]}},
    ],
}


@pytest.fixture(scope="module")
def pm():
    """Built-ins plus the test doubles."""
    return get_plugin_manager(autoload=False, plugins=[DoublesPlugin()])


def write(tmp_path: Path, data: object, name: str = "run.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def issues_of(tmp_path: Path, data: object, pm, name: str = "bad.yaml") -> list[str]:
    path = write(tmp_path, data, name)
    with pytest.raises(ConfigValidationError) as err:
        resolve(load_config(path), pm)
    lines = str(err.value).splitlines()
    assert len(lines) == len(err.value.issues)
    assert all(line.startswith(f"{path}: ") for line in lines)
    return [line[len(f"{path}: "):] for line in lines]


# -- shipped configs ---------------------------------------------------------------------
def test_configs_dir_is_not_empty() -> None:
    assert len(CONFIGS) >= 3


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_every_shipped_config_validates(path: Path) -> None:
    skip_if_config_needs_shared(path)
    resolved = resolve(load_config(path), get_plugin_manager(autoload=False))
    assert resolved.source == str(path)
    json.dumps(resolved.model_dump(mode="json"))


def test_schema_lists_every_stage_and_backend_kind() -> None:
    assert tuple(StagesConfig.model_fields) == STAGE_KINDS
    assert tuple(STAGE_INTERFACES) == STAGE_KINDS
    assert tuple(BackendsConfig.model_fields) == BACKEND_KINDS
    schema = RunConfig.model_json_schema()
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) == {"mesh", "N", "frames", "keyframes"}


# -- resolution ----------------------------------------------------------------------------
def test_resolved_config_is_explicit_and_reproducible(tmp_path, pm) -> None:
    data = dict(BASE, stages={"matcher": {"name": "double", "options": {"integer": True}}},
                backends={"lp": "highs-milp", "poisson": {"name": "amg-sa",
                                                        "options": {"tol": 1e-9}}})
    resolved = resolve(load_config(write(tmp_path, data)), pm)
    # every default filled in
    assert resolved.mesh.name == "icosphere" and resolved.mesh.options == {"subdivisions": 2}
    assert resolved.backends["poisson"].options["tol"] == 1e-9
    assert resolved.backends["poisson"].options["maxiter"] == 500
    assert set(resolved.backends) == set(BACKEND_KINDS)
    assert [k.t for k in resolved.keyframes] == [0.0, 1.0]
    assert resolved.keyframes[1].frame_index == 6
    assert resolved.keyframes[0].design == {"method": "smoothest", "constraints": []}
    assert resolved.keyframes[1].design == {
        "method": "prescribed", "singularities": [{"vertex": 3, "index": 1}],
        "boundary_indices": None, "generator_indices": None, "theta0": 0.0, "verify": True,
        "legalize": True, "margin": 0.05,
    }
    m = resolved.stages["matcher"]
    assert m.options == {"integer": True, "tolerance": 1e-9}
    assert m.backend == resolved.backends["lp"]  # integer=True needs milp: highs-milp has it
    assert m.backend.options["mip_rel_gap"] == 1e-9
    assert resolved.missing_stages == []  # every stage kind has a built-in
    assert resolved.plugins[0].distribution == "polarinterp"
    # serialisable, and reproducible from its own dump
    dumped = json.loads(json.dumps(resolved.model_dump(mode="json")))
    assert ResolvedConfig.model_validate(dumped) == resolved
    again = resolve(resolved.to_run_config(), pm)
    assert again.model_dump(exclude={"source"}) == resolved.model_dump(exclude={"source"})
    assert again.fingerprint() == resolved.fingerprint()
    other = resolve(parse_config(dict(data, seed=1)), pm)
    assert other.fingerprint() != resolved.fingerprint()


def test_default_backend_honours_required_capability(tmp_path, pm) -> None:
    data = dict(BASE, stages={"matcher": {"name": "double-milp"}})
    resolved = resolve(load_config(write(tmp_path, data)), pm)
    assert resolved.backends["lp"].name == "highs-lp"          # run-wide default
    assert resolved.stages["matcher"].backend.name == "highs-milp"  # first with milp
    plain = resolve(load_config(write(tmp_path, dict(BASE, stages={"matcher": "double"}))), pm)
    assert plain.stages["matcher"].backend.name == "highs-lp"


def test_stage_backend_override_and_shared_instances(tmp_path, pm) -> None:
    data = dict(BASE, stages={"matcher": {"name": "double", "backend": "double-milp",
                                          "backend_options": {}}},
                backends={"lp": "double-lp", "geodesic": "double-geodesic"})
    resolved = resolve(load_config(write(tmp_path, data)), pm)
    assert resolved.backends["lp"].name == "double-lp"
    assert resolved.stages["matcher"].backend.name == "double-milp"
    stages = assemble(resolved.choices, pm).stages
    matcher = stages["matcher"]
    assert matcher.backend("lp").name == "double-milp"
    assert matcher.backend("geodesic").name == "double-geodesic"
    same = resolve(load_config(write(tmp_path, dict(data, stages={"matcher": "double"}),
                                     "b.yaml")), pm)
    built = assemble(same.choices, pm).stages
    assert built["matcher"].backend("lp").name == "double-lp"


def test_relative_paths_resolve_against_the_config_dir(tmp_path, pm, monkeypatch) -> None:
    sub = tmp_path / "cfgs"
    (sub / "data").mkdir(parents=True)
    for name in ("mesh.obj", "data/a.rawfield", "b.npz"):
        (sub / name).write_text("")
    data = dict(BASE, mesh="mesh.obj",
                keyframes=[{"rawfield": "data/a.rawfield"}, {"npz": "b.npz", "frame": 2}])
    path = write(sub, data)
    monkeypatch.chdir(tmp_path)
    resolved = resolve(load_config(Path("cfgs") / "run.yaml"), pm)
    assert resolved.mesh.path == str((sub / "mesh.obj").resolve())
    assert resolved.keyframes[0].rawfield == str((sub / "data" / "a.rawfield").resolve())
    assert resolved.keyframes[1].npz == str((sub / "b.npz").resolve())
    assert resolved.keyframes[1].frame == 2
    (sub / "b.npz").unlink()
    with pytest.raises(ConfigValidationError, match=r"keyframes\[1\]\.npz: file not found"):
        resolve(load_config(path), pm)


def test_mesh_spec_forms(tmp_path, pm) -> None:
    r = resolve(parse_config(dict(BASE, mesh="icosphere:3")), pm)
    assert r.mesh.options == {"subdivisions": 3}
    r = resolve(parse_config(dict(BASE, mesh={"name": "torus", "options": {"nu": 24}})), pm)
    assert (r.mesh.name, r.mesh.options) == ("torus", {"nu": 24})
    cfg = parse_config(dict(BASE, mesh="meshes/thing.off"))
    assert cfg.mesh.path == Path("meshes/thing.off") and cfg.mesh.name is None


def test_any_genus_spelled_as_on_the_command_line(tmp_path, pm) -> None:
    """``genusG[:RES]`` as the CLI takes it: genus2 and genus3 are meshes of their own,
    any other genus is the ``genus`` mesh with its options filled in."""
    for spec, want in [("genus4", ("genus", {"genus": 4, "resolution": 4})),
                       ("genus5:3", ("genus", {"genus": 5, "resolution": 3})),
                       ("genus:6", ("genus", {"genus": 6, "resolution": 4})),
                       ("genus3:5", ("genus3", {"resolution": 5}))]:  # fmt: skip
        r = resolve(parse_config(dict(BASE, mesh=spec)), pm)
        assert (r.mesh.name, r.mesh.options) == want, spec
    r = resolve(parse_config(dict(BASE, mesh={"name": "genus4", "options": {"resolution": 2}})),
                pm)  # fmt: skip
    assert r.mesh.options == {"genus": 4, "resolution": 2}
    r = resolve(parse_config(dict(BASE, mesh="Genus4")), pm)  # any case, as the CLI
    assert (r.mesh.name, r.mesh.options) == ("genus", {"genus": 4, "resolution": 4})
    lines = issues_of(tmp_path, dict(BASE, mesh="genus1"), pm)
    assert lines[0].startswith("mesh: built-in mesh 'genus1': genus must be >= 2"), lines
    assert "use torus" in lines[0]
    lines = issues_of(tmp_path, dict(BASE, mesh={"name": "genus5", "options": {"genus": 3}}),
                      pm)  # fmt: skip
    assert lines[0].startswith("mesh.options.genus: 3 contradicts the mesh name"), lines
    lines = issues_of(tmp_path, dict(BASE, mesh={"name": "genus", "options": {"genus": 1}}), pm)
    assert lines[0].startswith("mesh.options.genus: "), lines
    from polarinterp.mesh import TriMesh

    rec = pm.mesh("genus")
    mesh = rec.factory(rec.options_model(genus=4, resolution=2))
    assert isinstance(mesh, TriMesh) and mesh.genus == 4


def test_loop_and_cycle_ids_read_back_from_json(tmp_path, pm) -> None:
    """A resolved config written as JSON has string keys: they are the ids they spell."""
    from polarinterp.config.models import PrescribedDesign

    d = PrescribedDesign.model_validate(
        {"method": "prescribed", "boundary_indices": {"0": 2}, "generator_indices": {"1": 1}}
    )
    assert d.boundary_indices == {0: 2} and d.generator_indices == {1: 1}
    with pytest.raises(ValueError):
        PrescribedDesign.model_validate({"method": "prescribed", "boundary_indices": {"x": 2}})


def test_three_keyframes_default_times() -> None:
    kf = BASE["keyframes"]
    cfg = parse_config(dict(BASE, frames=7, keyframes=[kf[0], kf[1], kf[0]]))
    assert cfg.keyframe_times() == [0.0, 4 / 7, 1.0]


# -- bad configs ---------------------------------------------------------------------------
def test_unknown_stage(tmp_path, pm) -> None:
    lines = issues_of(tmp_path, dict(BASE, stages={"matchr": "double"}), pm)
    assert lines == [
        "stages.matchr: unknown stage 'matchr' — choose one of: " + ", ".join(sorted(STAGE_KINDS))
        + " (did you mean 'matcher'?)"
    ]


def test_unknown_stage_implementation(tmp_path, pm) -> None:
    lines = issues_of(tmp_path, dict(BASE, stages={"matcher": "doubel"}), pm)
    assert lines == ["stages.matcher.name: unknown matcher 'doubel' — "
                     "choose one of: cvxpy, double, double-milp, flow, lp, milp "
                     "(did you mean 'double'?)"]
    none = get_plugin_manager(
        autoload=False, builtins=["polarinterp.backends", "polarinterp.mesh.builtins"]
    )
    lines = issues_of(tmp_path, dict(BASE, stages={"splatter": "x"}), none)
    assert lines == ["stages.splatter.name: unknown splatter 'x' — "
                     "no implementation of stage 'splatter' is registered"]


def test_unknown_backend(tmp_path, pm) -> None:
    lines = issues_of(tmp_path, dict(BASE, stages={"matcher": {"name": "double",
                                                               "backend": "higs"}}), pm)
    assert len(lines) == 1
    assert lines[0].startswith("stages.matcher.backend: unknown lp backend 'higs' — choose one "
                               "of: cvxpy, double-lp, double-milp, double-missing, highs-ipm, ")
    assert lines[0].endswith("(did you mean 'highs-lp'?)")
    lines = issues_of(tmp_path, dict(BASE, backends={"poisson": "scipy-drect"}), pm)
    assert lines[0].startswith("backends.poisson.name: unknown poisson backend 'scipy-drect'")
    assert "did you mean 'scipy-direct'" in lines[0]
    lines = issues_of(tmp_path, dict(BASE, backends={"qp": "x"}), pm)
    assert lines[0].startswith("backends.qp: unknown backend kind 'qp' — choose one of: ")


def test_misspelt_options(tmp_path, pm) -> None:
    data = dict(BASE, stages={"matcher": {"name": "double", "options": {"integr": True}}},
                backends={"lp": {"name": "highs-lp", "options": {"presolv": False}}})
    lines = issues_of(tmp_path, data, pm)
    assert ("backends.lp.options.presolv: unknown option 'presolv' — choose one of: "
            "dual_feasibility_tolerance, presolve, primal_feasibility_tolerance, threads, "
            "time_limit (did you mean 'presolve'?)") in lines
    assert ("stages.matcher.options.integr: unknown option 'integr' — choose one of: "
            "integer, tolerance (did you mean 'integer'?)") in lines
    for stage in ({"name": "double-milp", "backend_options": {"mip_gap": 1}},   # default
                  {"name": "double", "backend_options": {"mip_gap": 1}},        # run-wide
                  {"name": "double", "backend": "highs-milp",
                   "backend_options": {"mip_gap": 1}}):                          # named
        lines = issues_of(tmp_path, dict(BASE, stages={"matcher": stage}), pm)
        assert len(lines) == 1
        assert lines[0].startswith("stages.matcher.backend_options.mip_gap: unknown option")
    lines = issues_of(tmp_path, dict(BASE, outptu={}), pm)
    assert lines[0].startswith("outptu: unknown key 'outptu'") and "output" in lines[0]


@pytest.mark.parametrize(("key", "value"), [
    ("presolve", "no"), ("presolve", 1), ("threads", "2"), ("threads", 2.0), ("threads", True),
    ("time_limit", "10"), ("primal_feasibility_tolerance", True),
])  # fmt: skip
def test_implementation_options_are_as_strict_as_the_config(tmp_path, pm, key, value) -> None:
    """Options are validated as strictly as a config's own keys, whatever the options
    model says (pydantic would otherwise read 'no' as False, '2' and 2.0 as 2)."""
    data = dict(BASE, backends={"lp": {"name": "highs-lp", "options": {key: value}}})
    (line,) = issues_of(tmp_path, data, pm)
    assert line.startswith(f"backends.lp.options.{key}: input should be a valid "), line


def test_strict_options_still_take_what_yaml_gives(tmp_path, pm) -> None:
    """An integer is a float, a list is a tuple, 1e-9 is a number; a resolved config
    read back from JSON validates again."""
    data = dict(BASE, backends={"lp": {"name": "highs-lp", "options": {
        "time_limit": 10, "primal_feasibility_tolerance": 1e-9, "threads": 1}}},
        stages={"splatter": {"name": "geodesic", "options": {"loop_times": [0.2, 0.8]}}})
    resolved = resolve(load_config(write(tmp_path, data, "ok.yaml")), pm)
    assert resolved.backends["lp"].options["time_limit"] == 10.0
    assert resolved.stages["splatter"].options["loop_times"] == [0.2, 0.8]
    dumped = json.loads(json.dumps(resolved.to_run_config().model_dump(mode="json")))
    again = resolve(parse_config(dumped, source="back"), pm)
    assert again.stages["splatter"].options == resolved.stages["splatter"].options


@pytest.mark.parametrize(("stage", "line"), [
    ({"splatter": {"name": "geodesic", "options": {"spread": "maybe"}}},
     "stages.splatter.options.spread: input should be a valid boolean or 'auto' (got 'maybe')"),
    ({"detail_interpolator": {"name": "cg", "options": {"preconditioner": 3}}},
     "stages.detail_interpolator.options.preconditioner: input should be 'kronecker', 'block' "
     "or 'none' or a valid boolean (got 3)"),
])  # fmt: skip
def test_a_value_no_member_of_a_union_takes_is_one_line_listing_them(tmp_path, pm, stage,
                                                                     line) -> None:  # fmt: skip
    """No pydantic member tag (literal['auto']) in the key, and every alternative named."""
    assert issues_of(tmp_path, dict(BASE, stages=stage), pm) == [line]


def test_wrong_types(tmp_path, pm) -> None:
    data = dict(BASE, N="four", keyframes=[{"design": {"method": "prescribed",
                                                       "singularities": [{"vertex": -1,
                                                                          "index": 1}]}},
                                           BASE["keyframes"][1]])
    lines = issues_of(tmp_path, data, pm)
    assert any(line.startswith("N: input should be a valid integer") and "'four'" in line
               for line in lines)
    assert any(line.startswith("keyframes[0].design.singularities[0].vertex: input should be "
                               "greater than or equal to 0") for line in lines)
    lines = issues_of(tmp_path, dict(BASE, stages={"synchronizer": {
        "name": "double", "options": {"iterations": "many"}}}), pm)
    assert lines[0].startswith("stages.synchronizer.options.iterations: input should be a "
                               "valid integer")
    lines = issues_of(tmp_path, dict(BASE, backends={"lp": {"name": "highs-lp",
                                                            "options": {"threads": -2}}}), pm)
    assert lines[0].startswith("backends.lp.options.threads: input should be greater than")


def test_missing_required_keys(tmp_path, pm) -> None:
    data = {k: v for k, v in BASE.items() if k not in ("N", "keyframes")}
    lines = issues_of(tmp_path, data, pm)
    assert lines == ["N: required key is missing", "keyframes: required key is missing"]
    lines = issues_of(tmp_path, dict(BASE, keyframes=[{"t": 0.0}, {"t": 1.0}]), pm)
    assert lines[0] == "keyframes[0]: give exactly one of 'rawfield', 'npz' or 'design'"


def test_backend_lacking_required_capability(tmp_path, pm) -> None:
    data = dict(BASE, stages={"matcher": {"name": "double-milp", "backend": "highs-lp"}})
    lines = issues_of(tmp_path, data, pm)
    assert lines == ["stages.matcher.backend: lp backend 'highs-lp' lacks capability 'milp' "
                     "required by matcher 'double-milp' — choose one of: cvxpy, double-milp, "
                     "double-missing (unavailable), highs-milp"]
    # capability required by an option value
    data = dict(BASE, stages={"matcher": {"name": "double", "backend": "double-lp",
                                          "options": {"integer": True}}})
    assert "lacks capability 'milp'" in issues_of(tmp_path, data, pm)[0]
    # a named run-wide backend that cannot serve the stage is reported, not overridden
    data = dict(BASE, backends={"lp": "highs-lp"}, stages={"matcher": "double-milp"})
    line = issues_of(tmp_path, data, pm)[0]
    assert line.startswith("stages.matcher.backend: run-wide lp backend 'highs-lp' "
                           "(backends.lp) lacks 'milp'")
    assert "set stages.matcher.backend to one of:" in line


def test_unavailable_backend_names_module_and_extra(tmp_path, pm) -> None:
    data = dict(BASE, backends={"lp": "double-missing"})
    lines = issues_of(tmp_path, data, pm)
    assert lines == [f"backends.lp.name: lp backend 'double-missing' is unavailable: missing "
                     f"module '{MISSING_MODULE}' (install with: pip install 'polarinterp[fast]')"]


def test_stage_without_backend_kind_rejects_backend(tmp_path, pm) -> None:
    data = dict(BASE, stages={"synchronizer": {"name": "double", "backend": "scs"}})
    assert issues_of(tmp_path, data, pm) == [
        "stages.synchronizer.backend: synchronizer 'double' uses no backend — remove this key"
    ]


def test_unknown_mesh_and_plugins(tmp_path, pm) -> None:
    lines = issues_of(tmp_path, dict(BASE, mesh="icosphre", plugins=["nope"]), pm)
    assert lines[0].startswith("plugins[0]: plugin 'nope' is not installed — choose one of: ")
    assert lines[1].startswith("mesh: unknown built-in mesh 'icosphre' — choose one of: ")
    assert lines[1].endswith("(did you mean 'icosphere'?)")
    lines = issues_of(tmp_path, dict(BASE, mesh="nothere.obj"), pm)
    assert lines[0].startswith("mesh: mesh file not found: ")
    lines = issues_of(tmp_path, dict(BASE, mesh="model.stl"), pm)
    assert lines == ["mesh: unsupported mesh format '.stl' — choose one of: .obj, .off, .ply"]


def test_errors_are_collected_together(tmp_path, pm) -> None:
    data = dict(BASE, mesh="icosphre",
                stages={"matcher": {"name": "double", "backend": "higs",
                                    "options": {"tolerance": "x"}},
                        "synchronizer": "nope"},
                backends={"sdp": "scss"})
    lines = issues_of(tmp_path, data, pm)
    assert [line.split(":")[0] for line in lines] == [
        "mesh", "backends.sdp.name", "stages.matcher.options.tolerance",
        "stages.matcher.backend", "stages.synchronizer.name",
    ]


def test_design_spec_rules(tmp_path, pm) -> None:
    kf1 = BASE["keyframes"][1]
    data = dict(BASE, keyframes=[
        {"design": {"method": "smoothest", "constraints": [{"face": 0}]}},
        {"design": {"method": "prescribed", "singularities": [{"vertex": 3, "index": 1},
                                                              {"vertex": 3, "index": 2}]}},
        {"design": {"method": "prescribed", "singularities": [{"vertex": 4, "index": 0}]}},
        kf1,
    ])
    assert issues_of(tmp_path, data, pm) == [
        "keyframes[0].design.constraints[0]: give exactly one of 'angle' or 'vector'",
        "keyframes[1].design.singularities: vertex 3 is given twice",
        "keyframes[2].design.singularities[0].index: index numerator 0 is not a singularity "
        "(leave the vertex out)",
    ]
    ok = parse_config(dict(BASE, keyframes=[
        {"design": {"method": "prescribed", "boundary_indices": {0: -1}}},
        {"design": {"method": "smoothest", "constraints": [{"face": 2, "vector": [1, 0, 0]}]}},
    ]))
    assert ok.keyframes[0].design.boundary_indices == {0: -1}


def test_keyframe_time_rules(tmp_path, pm) -> None:
    kf = BASE["keyframes"]
    cases = {  # each line names the keyframe's 't'
        "keyframes[1].t: give 't' for every keyframe or for none": [dict(kf[0], t=0.0), kf[1]],
        "keyframes[0].t: keyframe times must start at 0, got 0.1": [dict(kf[0], t=0.1),
                                                                     dict(kf[1], t=1.0)],
        "keyframes[1].t: keyframe times must end at 1, got 0.9": [dict(kf[0], t=0.0),
                                                                   dict(kf[1], t=0.9)],
        "keyframes[1].t: keyframe time 0.25 does not fall on a frame": [
            dict(kf[0], t=0.0), dict(kf[1], t=0.25), dict(kf[0], t=1.0)],
        "keyframes[2].t: keyframe times must be strictly increasing (0.5 after 0.5)": [
            dict(kf[0], t=0.0), dict(kf[1], t=0.5), dict(kf[0], t=0.5), dict(kf[1], t=1.0)],
        # validate said ok and run refused it without the file's name
        "keyframes[1].t: keyframe time 1e-320 falls on frame 0, as keyframe 0's time 0.0 does": [
            dict(kf[0], t=0.0), dict(kf[1], t=1e-320), dict(kf[0], t=1.0)],
    }
    from pydantic import ValidationError

    from polarinterp.config import RunConfig

    for expected, keyframes in cases.items():
        lines = issues_of(tmp_path, dict(BASE, keyframes=keyframes), pm)
        assert expected in lines[0], (expected, lines)
        assert lines[0].count("keyframes[") == 1, lines  # named once
        # in Python, pydantic's own message names the key too (it puts the error at the
        # model's root)
        with pytest.raises(ValidationError) as err:
            RunConfig.model_validate(dict(BASE, keyframes=keyframes))
        assert expected in str(err.value), (expected, str(err.value))
    lines = issues_of(tmp_path, dict(BASE, keyframes=[kf[0]]), pm)
    assert lines[0].startswith("keyframes: list should have at least 2 items")


def test_file_level_errors(tmp_path, pm) -> None:
    path = write(tmp_path, "mesh: [unclosed\n", "syntax.yaml")
    with pytest.raises(ConfigValidationError, match=r"syntax\.yaml: invalid YAML: .*line 2"):
        load_config(path)
    with pytest.raises(ConfigValidationError, match="config is empty"):
        load_config(write(tmp_path, "", "empty.yaml"))
    with pytest.raises(ConfigValidationError, match="top level must be a mapping, not list"):
        load_config(write(tmp_path, "- 1\n", "list.yaml"))
    with pytest.raises(ConfigValidationError, match="config file not found"):
        load_config(tmp_path / "absent.yaml")


def test_build_mesh_from_builtin_and_file(tmp_path, pm) -> None:
    from polarinterp.run import build_mesh

    r = resolve(parse_config(dict(BASE, mesh="builtin:icosphere:1")), pm)
    assert r.mesh.options == {"subdivisions": 1}
    mesh = build_mesh(r.mesh, pm)
    assert mesh.V.shape == (42, 3)
    obj = tmp_path / "tet.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    r = resolve(parse_config(dict(BASE, mesh=str(obj))), pm)
    assert build_mesh(r.mesh, pm).F.shape == (4, 3)


def test_issue_order_follows_the_file(tmp_path, pm) -> None:
    data = dict(BASE, mesh="absent.obj", keyframes=[{"rawfield": "a.rawfield"},
                                                    BASE["keyframes"][1]],
                stages={"matcher": "nope"})
    lines = issues_of(tmp_path, data, pm)
    assert [line.split(":")[0] for line in lines] == [
        "mesh", "keyframes[0].rawfield", "stages.matcher.name"]


def test_file_paths_expand_environment_variables(tmp_path, monkeypatch) -> None:
    """``${NAME:-default}`` in a file path: the variable when set, else the default, both
    relative to the config file; names are not expanded."""
    from polarinterp.config import load_config

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "mesh: ${MESHES_FOR_TEST:-a}/m.obj\nN: 1\nframes: 2\nkeyframes:\n"
        "  - rawfield: ${MESHES_FOR_TEST:-a}/k.rawfield\n  - design: {method: smoothest}\n"
    )
    monkeypatch.delenv("MESHES_FOR_TEST", raising=False)
    c = load_config(cfg)
    assert c.mesh.path == tmp_path / "a" / "m.obj"
    assert c.keyframes[0].rawfield == tmp_path / "a" / "k.rawfield"
    monkeypatch.setenv("MESHES_FOR_TEST", str(tmp_path / "b"))
    c = load_config(cfg)
    assert c.mesh.path == tmp_path / "b" / "m.obj"
    assert c.keyframes[0].rawfield == tmp_path / "b" / "k.rawfield"


def test_strict_options_take_numpy_values_and_non_finite_numbers_as_yaml_would(pm) -> None:
    import numpy as np
    from pydantic import ValidationError

    from polarinterp.options import validate_config_options

    lp = pm.backend("lp", "highs-lp").options_model
    got = validate_config_options(lp, {"threads": np.int64(2), "time_limit": np.float64(3)})
    assert (got.threads, got.time_limit) == (2, 3.0)
    splat = pm.stage("splatter", "geodesic").options_model
    assert validate_config_options(splat, {"loop_times": np.array([0.2, 0.8])}).loop_times == (
        0.2, 0.8)
    with pytest.raises(ValidationError, match=r"loop_times must satisfy 0 <= t1 < t2 <= 1"):
        validate_config_options(splat, {"loop_times": [0.25, float("inf")]})  # the range, not
        # the list-for-a-tuple of Python's strict mode
