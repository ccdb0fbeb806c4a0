"""The metrics' fast paths against the code they replaced (exact integers, identical bits).

* :func:`polarinterp.field.frame_indices.frame_indices` (integer arithmetic on the edges
  that wrap) against :func:`polarinterp.field.field_indices` frame by frame, on every
  generated topology, several N, smooth fields with singularities, the same fields with
  every face turned by a random multiple of ``2π/N`` (every edge wraps), uniform random
  angles, and the real fields of the shared meshes;
* ``wrap_angle`` (which skips ``np.mod`` where the angle is in range) against
  ``half − np.mod(half − x, period)``, bit for bit;
* ``angle_changes`` / ``StepStats`` (``wrap`` instead of the complex exponential)
  against the old ``np.diff`` / ``exp`` / ``angle`` formula (to rounding; exactly
  ``|Δφ|`` where nothing wraps), and the frame sinks (``FrameMetrics``,
  ``BaselineMetrics``) against a copy of their old per-frame loops (integers and flags
  exactly, the angle changes to rounding).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from polarinterp.errors import InputError, TopologyError
from polarinterp.field import NRoSyField, field_indices
from polarinterp.field.frame_indices import (
    ANGLE_BOUND,
    IndexOperator,
    compact_indices,
    frame_indices,
    index_dtype,
)
from polarinterp.mesh import TriMesh
from polarinterp.mesh.geometry import wrap_angle
from polarinterp.run.frame_metrics import BaselineMetrics, FrameMetrics, StepStats, angle_changes
from tests.conftest import shared_file
from tests.meshes import GENERATED, generated


def _smooth(mesh: TriMesh, rng: np.random.Generator, frames: int) -> np.ndarray:
    """Fields ``(frames, |F|)`` with singularities: windings about the axes, drifting."""
    c = mesh.V[mesh.F].mean(axis=1)
    out = []
    for k in range(frames):
        w = rng.integers(-3, 4, size=2)
        q = c[rng.integers(mesh.n_faces)] + 1e-3  # a winding about a point of the surface
        phi = w[0] * np.arctan2(c[:, 1], c[:, 0]) + w[1] * np.arctan2(c[:, 2], c[:, 0] + 0.3)
        phi += rng.integers(1, 3) * np.arctan2(c[:, 1] - q[1], c[:, 0] - q[0])
        out.append(phi + 0.4 * np.sin(3 * c[:, 2] + 0.2 * k) + 0.01 * k)
    return np.asarray(out)


def _reference(mesh: TriMesh, N: int, angles: np.ndarray) -> list:
    return [field_indices(mesh, NRoSyField.unit(N, a))[1] for a in angles]


def _assert_same(mesh: TriMesh, N: int, angles: np.ndarray) -> None:
    got = frame_indices(mesh, N, angles)
    ref = _reference(mesh, N, angles)
    for j, r in enumerate(ref):
        assert np.array_equal(got.vertex[j], r.vertex), j
        assert np.array_equal(got.boundary[j], r.boundary), j
        assert np.array_equal(got.generator[j], r.generator), j
        assert bool(got.theorem_holds[j]) == r.theorem_holds
    assert got.vertex.dtype == np.int64 and got.vertex.shape == (len(ref), mesh.n_vertices)


@pytest.mark.parametrize("spec", GENERATED)
@pytest.mark.parametrize("N", [1, 2, 4, 7])
def test_frame_indices_equal_field_indices(spec: str, N: int) -> None:
    mesh = generated(spec)
    rng = np.random.default_rng(hash((spec, N)) % 2**32)
    smooth = _smooth(mesh, rng, 4)
    turned = smooth + (2 * np.pi / N) * rng.integers(-5, 6, size=smooth.shape)
    uniform = rng.uniform(-20, 20, size=(3, mesh.n_faces))
    frames = np.concatenate([smooth, turned, uniform])
    _assert_same(mesh, N, frames)
    ref = _reference(mesh, N, smooth)
    assert any(np.count_nonzero(r.vertex) for r in ref)  # singular fields are covered
    # a field and its symmetric turns have the same indices
    got = frame_indices(mesh, N, turned)
    assert np.array_equal(got.vertex, frame_indices(mesh, N, smooth).vertex)


def test_frame_indices_one_frame_and_empty_block() -> None:
    mesh = generated("annulus")
    a = _smooth(mesh, np.random.default_rng(3), 1)[0]
    one = frame_indices(mesh, 4, a)
    assert one.vertex.shape == (1, mesh.n_vertices) and one.boundary.shape == (1, 2)
    none = frame_indices(mesh, 4, np.zeros((0, mesh.n_faces)))
    assert none.vertex.shape == (0, mesh.n_vertices) and none.generator.shape == (0, 0)


@pytest.mark.parametrize("N", [1, 3, 4])
def test_wrap_counts_at_the_edges_of_the_range(N: int) -> None:
    """``k_e`` where ``half − x_e`` is within rounding of a multiple of ``p``: ``np.mod``'s."""
    mesh = generated("torus")
    op = IndexOperator.of(mesh)
    p, half = 2 * np.pi / N, np.pi / N
    rng = np.random.default_rng(N)
    ne = op.edges.size
    K = rng.integers(-4, 5, ne)
    tiny = rng.choice([0.0, 1e-17, -1e-17, 1e-16, -1e-16, 3e-16, -3e-16, 1e-9], ne)
    x = half - K * p + tiny  # y = half − x sits on, or next to, a multiple of p
    x[: ne // 4] = rng.uniform(-30, 30, ne // 4)  # and some anywhere
    angles = np.zeros(mesh.n_faces)
    probe = dataclasses.replace(op, transport=-x, _base={})  # x_e = 0 − 0 − ρ_e
    eps = 8 * float(np.spacing(probe.rho_max + 4 * np.pi / N + 100))
    e, k = probe.wrap_counts(angles, N, eps)
    assert e is None  # most wrap: the floor path, with np.mod near the boundaries
    xf = np.zeros(ne) - (-x)  # x as principal_matching computes it
    theta = wrap_angle(xf, p)
    assert np.array_equal(k, np.rint((theta - xf) / p))


def test_large_angles_take_the_frame_by_frame_path() -> None:
    mesh = generated("torus")
    rng = np.random.default_rng(5)
    a = _smooth(mesh, rng, 2) + 4 * ANGLE_BOUND
    _assert_same(mesh, 4, a)


def test_a_transport_that_does_not_close_is_a_topology_error() -> None:
    mesh = generated("icosphere:3")
    op = IndexOperator.of(mesh)
    bad = dataclasses.replace(op, defect=op.defect + 0.01, _base={})
    with pytest.raises(TopologyError, match=r"vertex .* not an integer"):
        bad.base(4)


@pytest.mark.parametrize(
    ("mesh_name", "field_name"),
    [("bumpy.off", "bumpy.rawfield"), ("lilium.obj", "lilium.rawfield"),
     ("rockerarm.obj", "rockerarm.rawfield")],
)  # fmt: skip
def test_frame_indices_on_real_fields(mesh_name: str, field_name: str) -> None:
    from polarinterp.io.fields import load_field

    mesh = TriMesh.load(shared_file(mesh_name))
    f = load_field(mesh, shared_file(field_name))
    rng = np.random.default_rng(11)
    p = 2 * np.pi / f.N
    frames = np.stack([f.angles, f.angles + p * rng.integers(-3, 4, f.n_faces),
                       f.angles + 0.05 * rng.standard_normal(f.n_faces)])  # fmt: skip
    _assert_same(mesh, f.N, frames)


def test_index_dtype_is_the_smallest_that_holds_the_range() -> None:
    assert index_dtype(-128, 127) == np.int8
    assert index_dtype(-129, 0) == np.int16
    assert index_dtype(0, 40000) == np.int32
    assert index_dtype(0, 2**40) == np.int64


# -- wrap_angle ------------------------------------------------------------------------------
@pytest.mark.parametrize("period", [2 * np.pi, np.pi, 2 * np.pi / 4, 2 * np.pi / 7, 0.3])
def test_wrap_angle_is_bit_identical_to_the_mod_formula(period: float) -> None:
    rng = np.random.default_rng(1)
    half = 0.5 * period
    specials = [0.0, -0.0, half, -half, period, -period, np.nextafter(half, 0),
                np.nextafter(-half, 0), 1e-300, -1e-300, 3 * period, np.inf, np.nan]  # fmt: skip
    for x in (rng.uniform(-0.4, 0.4, 1000) * period, rng.uniform(-50, 50, 1000),
              np.array(specials)):  # mostly in range, mostly not, edge cases  # fmt: skip
        with np.errstate(invalid="ignore"):  # np.mod(±inf) is nan, both ways
            ref = half - np.mod(half - x, period)
            got = wrap_angle(x, period)
        assert np.array_equal(got.view(np.int64), ref.view(np.int64))
    assert wrap_angle(7.0, period) == half - np.mod(half - 7.0, period)


# -- angle changes and the frame sinks -------------------------------------------------------
def _changes_ref(N: int, angles: np.ndarray) -> np.ndarray:
    d = np.diff(angles, axis=0)
    return np.abs(np.angle(np.exp(1j * N * d))) / N


@pytest.mark.parametrize("N", [1, 4, 6])
def test_angle_changes_equal_the_exponential_form(N: int) -> None:
    rng = np.random.default_rng(N)
    a = np.cumsum(rng.normal(0, 0.3, (9, 500)), axis=0) + rng.uniform(-100, 100, 500)
    a[3, :7] = a[2, :7] + np.array([0.0, -0.0, np.pi / N, -np.pi / N, 2 * np.pi / N, 1e-300, 7.0])
    got, ref = angle_changes(N, a), _changes_ref(N, a)
    assert np.all((got >= 0.0) & (got <= np.pi / N))
    # to the rounding of reducing N·Δφ by 2π: ulp(|N·Δφ|) / N (1e-15 rad at |N·Δφ| ≈ 8)
    tol = 2 * np.spacing(np.abs(N * np.diff(a, axis=0))) / N + 1e-16
    assert np.all(np.abs(got - ref) <= tol)
    d = np.abs(np.diff(a, axis=0))
    small = np.abs(N * np.diff(a, axis=0)) <= np.pi
    assert np.array_equal(got[small], d[small])  # no rounding where no wrap is needed
    s = StepStats(N)
    for lo, hi in [(0, 1), (1, 4), (4, 4), (4, 9)]:
        s.add(a[lo:hi])
    assert s.means == [float(x) for x in got.mean(axis=1)]
    assert s.maxes == [float(x) for x in got.max(axis=1)]
    assert s.count == got.size


def _assert_close(a: object, b: object, path: str = "") -> None:
    """Equal, floats to 1e-14 (the angle changes' rounding), everything else exactly."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            _assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(a, bool):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-14), path
    else:
        assert a == b and type(a) is type(b), path


class _OldFrameMetrics(FrameMetrics):
    """The per-frame loop ``FrameMetrics.put`` replaced (reference)."""

    def put(self, k, angles, magnitudes):
        mesh, N = self.mesh, self.N
        for j in range(len(angles)):
            kk = k + j
            f = NRoSyField(N, angles[j].copy(), magnitudes[j].copy())
            _, got = field_indices(mesh, f)
            vi, bi, gi = self._prescribed(kk)
            ok_v = bool(np.array_equal(got.vertex, vi))
            ok_b = bool(np.array_equal(got.boundary, bi))
            ok_g = bool(np.array_equal(got.generator, gi))
            th = int(vi.sum() + bi.sum()) == N * mesh.chi and got.theorem_holds
            self.theorem &= th
            if not (ok_v and ok_b and ok_g):
                self.mismatched.append(kk)
            self.frames.append({"t": float(self.times[kk]), "vertex_match": ok_v,
                                "boundary_match": ok_b, "generator_match": ok_g,
                                "index_theorem": th,
                                "n_singularities": int(np.count_nonzero(got.vertex)),
                                "extra_singular_vertices": [
                                    int(v) for v in np.flatnonzero(got.vertex != vi)]})  # fmt: skip
            if kk in self.keys:
                self.key_angles[kk] = angles[j].copy()
                self.key_err = max(self.key_err, float(f.angle_error(self.keys[kk]).max()))
        _old_steps(self.steps, angles)


class _OldBaselineMetrics(BaselineMetrics):
    """The per-frame loop ``BaselineMetrics.put`` replaced (reference)."""

    def put(self, k, angles, magnitudes):
        for j in range(len(angles)):
            f = NRoSyField(self.N, angles[j], np.where(magnitudes[j] > 0, magnitudes[j], 0.0))
            _, got = field_indices(self.mesh, f)
            self.counts.append(int(np.count_nonzero(got.vertex)))
            self.theorem &= got.theorem_holds
            if not (np.array_equal(got.vertex, self.i0.vertex)
                    or np.array_equal(got.vertex, self.i1.vertex)):  # fmt: skip
                self.changes.append(k + j)
        self.zero_faces += int(np.count_nonzero(np.asarray(magnitudes) == 0))
        if len(angles):
            if self.first is None:
                self.first = np.array(angles[0], dtype=float)
            self.last = np.array(angles[-1], dtype=float)
        _old_steps(self.steps, angles)


def _old_steps(steps: StepStats, angles: np.ndarray) -> None:
    """The old ``StepStats.add``: the block after the previous frame, ``np.diff``."""
    seq = angles if steps.prev is None else np.concatenate([steps.prev[None, :], angles])
    ch = _changes_ref(steps.N, seq)
    if ch.size:
        steps.means += [float(x) for x in ch.mean(axis=1)]
        steps.maxes += [float(x) for x in ch.max(axis=1)]
        steps.total += float(ch.sum())
        steps.count += ch.size
    steps.prev = np.asarray(angles[-1], dtype=float).copy()


@pytest.mark.parametrize("spec", ["torus", "annulus", "genus2"])
def test_frame_sinks_equal_their_old_loops(spec: str) -> None:
    mesh = generated(spec)
    N, n = 4, 11
    rng = np.random.default_rng(7)
    ang = _smooth(mesh, rng, n + 1)
    ang[5] += (2 * np.pi / N) * rng.integers(-2, 3, mesh.n_faces)
    mag = rng.uniform(0.5, 2.0, ang.shape)
    mag[3, :5] = 0.0
    keys = [NRoSyField(N, ang[0], mag[0]), NRoSyField(N, ang[n], mag[n])]
    times = np.arange(n + 1) / n
    pres = frame_indices(mesh, N, ang)
    pres.vertex[7, 0] += 1  # one mismatched frame
    out = []
    for cls in (FrameMetrics, _OldFrameMetrics):
        m = cls(mesh, N, times, [0, n], keys)
        m.prescribe(0, pres.vertex, pres.boundary, pres.generator)
        for a, b in [(0, 3), (3, 4), (4, 12)]:
            m.put(a, ang[a:b], mag[a:b])
        out.append(m.result(1e-12, []))
    _assert_close(out[0], out[1])
    assert out[0]["mismatched_frames"] == [7]
    base = []
    for cls in (BaselineMetrics, _OldBaselineMetrics):
        m = cls(mesh, keys[0], keys[1])
        for a, b in [(0, 5), (5, 12)]:
            m.put(a, ang[a:b], mag[a:b])
        base.append(m.result())
    _assert_close(base[0], base[1])
    assert base[0]["zero_faces"] == 5


def test_a_non_finite_frame_is_an_input_error_naming_the_face() -> None:
    mesh = generated("torus")
    N = 2
    ang = _smooth(mesh, np.random.default_rng(2), 3)
    ang[1, 17] = np.nan
    m = FrameMetrics(mesh, N, np.linspace(0, 1, 3), [0, 2],
                     [NRoSyField.unit(N, ang[0]), NRoSyField.unit(N, ang[2])])  # fmt: skip
    pres = frame_indices(mesh, N, ang[[0, 0, 2]])
    m.prescribe(0, pres.vertex, pres.boundary, pres.generator)
    with pytest.raises(InputError, match="face 17"):
        m.put(0, ang, np.ones_like(ang))


# -- the kept index arrays -------------------------------------------------------------------
def test_compact_indices_is_exact_and_smallest() -> None:
    a = np.array([[0, 3, -2], [1, 0, 0]], dtype=np.int64)
    c = compact_indices(a)
    assert c.dtype == np.int8 and np.array_equal(c, a)
    wide = compact_indices(np.array([0, 300, -5]))
    assert wide.dtype == np.int16 and wide.tolist() == [0, 300, -5]
    same = np.zeros(3, dtype=np.int8)
    assert compact_indices(same) is same
    assert compact_indices(np.zeros((0, 4), dtype=np.int64)).dtype == np.int8
    with pytest.raises(TypeError, match="integers"):
        compact_indices(np.zeros(3))


def test_a_run_keeps_its_vertex_indices_compact() -> None:
    from polarinterp.run import evaluate, interpolate
    from polarinterp.run.baseline import linear_segment
    from polarinterp.run.outputs import singularities_dict
    from tests.pipeline_helpers import design

    mesh = TriMesh.builtin("icosphere:3")
    f0 = design(mesh, 1, [((0, 0, 1), 1), ((0, 0, -1), 1)])
    f1 = design(mesh, 1, [((1, 0, 0), 1), ((-1, 0, 0), 1)])
    res = interpolate(mesh, f0, f1, 6)
    seg = res.segments[0]
    assert seg.vertex_indices.dtype == np.int8
    assert seg.stages["splatter"].vertex_indices is seg.vertex_indices
    assert res.vertex_indices.dtype == np.int8
    assert evaluate(res)["singularities_match"]
    frames = singularities_dict(res)["frames"]
    assert [sum(s["index"] for s in fr["singularities"]) for fr in frames] == [2] * 7
    # the same integers as the frames' own indices
    got = frame_indices(mesh, 1, res.angles).vertex
    assert np.array_equal(got, seg.vertex_indices)
    lin = linear_segment(mesh, f0, f1, 4, 0)
    assert lin.vertex_indices.dtype == np.int8
    assert np.array_equal(lin.vertex_indices, frame_indices(mesh, 1, lin.angles).vertex)


def test_linear_baseline_is_bit_identical_to_its_formula() -> None:
    from polarinterp.run.baseline import linear_baseline

    mesh = generated("annulus")
    rng = np.random.default_rng(9)
    N = 4
    f0 = NRoSyField(N, rng.uniform(-4, 4, mesh.n_faces), rng.uniform(0, 2, mesh.n_faces))
    f1 = NRoSyField(N, rng.uniform(-4, 4, mesh.n_faces), rng.uniform(0, 2, mesh.n_faces))
    t = np.linspace(0, 1, 7)[:, None]
    w = (1.0 - t) * f0.power()[None, :] + t * f1.power()[None, :]  # the old code
    for powers in (None, (f0.power(), f1.power())):
        ang, mag = linear_baseline(f0, f1, t[:, 0], powers=powers)
        assert np.array_equal(ang.view(np.int64), (np.angle(w) / N).view(np.int64))
        assert np.array_equal(mag.view(np.int64), np.abs(w).view(np.int64))
