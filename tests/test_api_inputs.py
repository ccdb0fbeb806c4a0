"""The Python API refuses what the configs refuse: a typed error naming the argument, not
a result of NaN times, a raw MemoryError or an AttributeError."""

from __future__ import annotations

import numpy as np
import pytest

from polarinterp.errors import InputError, ResourceError
from polarinterp.field.design import design_from_indices, design_smoothest
from polarinterp.mesh import TriMesh
from polarinterp.run import interpolate, interpolate_keyframes


@pytest.fixture(scope="module")
def case():
    m = TriMesh.builtin("icosphere:2")
    return m, design_smoothest(m, 4), design_smoothest(m, 4, {0: 0.5})


@pytest.mark.parametrize("times", [[0, np.nan], [0, np.inf], [-np.inf, 1], ["a", "b"], [1, 0],
                                   [0, 0.5, 1], [-1e308, 1e308], [0, 1e16]])  # fmt: skip
def test_key_times_must_be_increasing_finite_numbers(case, times) -> None:
    m, f0, f1 = case
    with pytest.raises(InputError, match="key times must be 2 strictly increasing finite"):
        interpolate_keyframes(m, [f0, f1], 4, times=times)


def test_a_run_too_large_for_memory_is_a_resource_error(case, monkeypatch) -> None:
    monkeypatch.delenv("POLARINTERP_NO_MEMORY_CHECK", raising=False)
    m, f0, f1 = case
    with pytest.raises(ResourceError, match=r"this run needs about .* of memory"):
        interpolate(m, f0, f1, 10**12)


@pytest.mark.parametrize("bad", [None, [1, 2], 3])
def test_prescribed_singularities_must_be_a_mapping(case, bad) -> None:
    with pytest.raises(InputError, match=r"singularities must be a mapping \{vertex: index"):
        design_from_indices(case[0], 1, bad)


@pytest.mark.parametrize("bad", [None, 3, ("torus",)])
def test_a_built_in_mesh_is_named_by_a_string(bad) -> None:
    with pytest.raises(InputError, match="a built-in mesh is named by a string"):
        TriMesh.builtin(bad)


def test_arguments_of_the_wrong_type_are_named(case) -> None:
    m, f0, f1 = case
    with pytest.raises(InputError, match=r"mesh must be a TriMesh .* not str"):
        interpolate("icosphere:3", f0, f1, 4)
    with pytest.raises(InputError, match=r"keyframe 0 must be an NRoSyField .* not ndarray"):
        interpolate(m, f0.angles, f1, 4)


def test_keyframe_values_and_choices_are_checked(case) -> None:
    from polarinterp.field import NRoSyField

    m, f0, f1 = case
    flipped = NRoSyField(4, f0.angles, -f0.magnitudes)  # ran: vectors crossing zero mid-run
    with pytest.raises(InputError, match=r"keyframe 0, face 0: angle .* magnitude -1\.0 "
                       r"\(angles finite, at most 1e\+06 rad .*; magnitudes finite and "
                       r">= 0\)"):  # fmt: skip
        interpolate(m, flipped, f1, 3)
    short = NRoSyField(4, f0.angles[:-1], f0.magnitudes[:-1])
    with pytest.raises(InputError, match=r"keyframe 1 has 319 faces but the mesh has 320"):
        interpolate(m, f0, short, 3)
    with pytest.raises(InputError, match=r"backends must be a mapping .* not list"):
        interpolate(m, f0, f1, 3, backends=["heat"])
    with pytest.raises(InputError, match=r"stages must be a mapping .* not str"):
        interpolate(m, f0, f1, 3, stages="milp")


@pytest.mark.parametrize("bad", [3, b"x.off", None])
def test_a_mesh_file_is_named_by_a_path(bad) -> None:
    with pytest.raises(InputError, match=r"a mesh file is named by a str or a pathlib\.Path"):
        TriMesh.from_file(bad)


def test_run_config_takes_the_yamls_data_as_a_mapping() -> None:
    from polarinterp.run import run_config
    from polarinterp.run.example import example_config

    data = example_config().model_dump(mode="json", exclude_none=True)
    data["frames"] = 2
    res = run_config(data, baseline=False)
    assert res.n_frames == 3
    for bad in (3, [1, 2]):
        with pytest.raises(InputError, match="run_config takes a config file, a mapping"):
            run_config(bad)


@pytest.mark.parametrize("N", ["4", None, 4.5, True, 0, 65])
def test_the_symmetry_order_is_checked_by_type_and_range(case, N) -> None:
    with pytest.raises(InputError, match="N must be an integer between 1 and 64"):
        design_smoothest(case[0], N)  # 'x' and None were a raw ValueError / TypeError


def test_library_messages_name_the_argument_not_the_command_line_flag(case) -> None:
    with pytest.raises(InputError, match=r"^align face 99999 (is )?out of range"):
        design_smoothest(case[0], 4, {99999: 0.5})
    with pytest.raises(InputError, match=r"^align angle of face 0 \(radians\)"):
        design_smoothest(case[0], 4, {0: float("nan")})


def test_field_functions_refuse_a_field_of_another_mesh_or_another_type() -> None:
    """decompose / field_indices indexed out of bounds (IndexError), None and a string
    were AttributeErrors, angle_error a broadcast ValueError."""
    import pytest

    from polarinterp.errors import InputError
    from polarinterp.field.design import design_smoothest
    from polarinterp.field.matching import field_indices
    from polarinterp.field.polar import decompose, reconstruct
    from polarinterp.mesh import TriMesh

    m1, m2 = TriMesh.load("icosphere:1"), TriMesh.load("icosphere:2")
    f1, f2 = design_smoothest(m1, 4), design_smoothest(m2, 4)
    for call, needle in [
        (lambda: decompose(m2, f1), "80 face angles but the mesh has 320 faces"),
        (lambda: field_indices(m2, f1), "80 face angles but the mesh has 320 faces"),
        (lambda: decompose(m2, None), "must be an NRoSyField"),
        (lambda: reconstruct(m2, "x"), "needs a PolarField"),
        (lambda: reconstruct(m2, decompose(m1, f1)), "a field of another mesh"),
        (lambda: f2.angle_error(f1), "320 faces with one of 80"),
    ]:
        with pytest.raises(InputError, match=needle):
            call()
    assert reconstruct(m2, decompose(m2, f2)).angle_error(f2).max() < 1e-12  # sound inputs


def test_keyframe_angles_beyond_a_configs_bound_are_refused(case) -> None:
    """Angles of 1e300 ran (a config caps them at 1e6 rad: sin and cos of such angles are
    rounding noise, and the frames with them)."""
    from polarinterp.field import NRoSyField

    m, f0, _ = case
    g = NRoSyField(4, np.full(m.n_faces, 1e300), np.ones(m.n_faces))
    with pytest.raises(InputError, match=r"keyframe 1, face 0: angle 1e\+300.*at most 1e\+06"):
        interpolate(m, f0, g, 2)
