"""The streamed closed form of eq. 8 against the code it replaced (bit for bit).

``_OldStream`` keeps the earlier :class:`ClosedDetailStream` block code verbatim (the
rotations of every row formed up to three times: for the legalisation with the two
keyframes stacked on every block, and twice more for eq. 8's objective). The current
stream forms each row's rotations once and hands them on; its detail functions, its
objectives and its legalisation report must be the same bits, block by block, on
problems with sub-edge offsets, corrected frames, dropped offsets and failed frames.
"""

from __future__ import annotations

import functools

import numpy as np
import polarinterp.plugins.detail_interpolator as di
import pytest

from polarinterp.field.design import design_from_indices
from polarinterp.mesh import TriMesh
from polarinterp.numerics import subedge
from polarinterp.numerics.legalize import interior_rotation
from polarinterp.stages import DetailProblem
from tests.meshes import generated
from tests.pipeline_helpers import interp, no_spread
from tests.test_continuity import _offset_case


class _OldStream(di.ClosedDetailStream):
    """The earlier block code, verbatim (``legalize_with_offsets`` looked up in the
    module at call time, so that a test's patch reaches both streams)."""

    def _accumulate(self, g, opt, out, known):
        th_opt = interior_rotation(self.mesh, g, opt)
        if known is not None:
            th_out = th_opt.copy()
            th_out[known[0]] = known[1]
        elif out is opt:
            th_out = th_opt
        else:
            th_out = interior_rotation(self.mesh, g, out)
        for k in range(out.shape[0]):
            if self.prev is not None:
                self.optimum += 0.5 * float(((th_opt[k] - self.prev[0]) ** 2).sum())
                self.objective += 0.5 * float(((th_out[k] - self.prev[1]) ** 2).sum())
            self.prev = (th_opt[k], th_out[k])

    def frames(self, start, stop):
        self.next = stop
        mesh, n = self.mesh, self.n
        g = np.asarray(self.problem.connection[start:stop], dtype=float)
        out = np.empty((stop - start, mesh.n_faces))
        ks = np.arange(max(start, 1), min(stop, n))  # the interior frames of the block
        rows = ks - start
        if start == 0:
            out[0] = self.psi0
        if stop == n + 1:
            out[-1] = self.psi1
        if ks.size:
            beta = mesh.face_laplacian_factor.solve(mesh.d1_reduced @ g[rows].T)
            t = ks / n
            phi = np.outer(self.a0, 1 - t) + np.outer(self.a1, t)
            full = (phi - beta)[mesh.face_group].T
            out[rows] = full - full.mean(axis=1, keepdims=True)
        opt = out.copy() if ks.size else out
        off = None
        if ks.size and self.problem.offsets is not None:
            off = np.asarray(self.problem.offsets[start:stop], dtype=float)
            full = out[rows] + off[rows]
            out[rows] = full - full.mean(axis=1, keepdims=True)
        known = None
        if self.options.legalize and ks.size:
            known = (rows, self._legalize(g, out, off, ks, rows))
        self._accumulate(g, opt, out, known)
        return out

    def _legalize(self, g, out, off, ks, rows):
        gs = np.vstack([self.g0[None], g[rows], self.gn[None]])
        ps = np.vstack([self.psi0[None], out[rows], self.psi1[None]])
        os_ = None
        if off is not None:
            os_ = np.zeros_like(ps)
            os_[1:-1] = off[rows]
        lr, dropped = di.legalize_with_offsets(
            self.mesh, int(self.problem.N), gs, ps, os_, margin=self.options.margin,
            warm=self.warm,
        )  # fmt: skip
        frame = {j + 1: int(k) for j, k in enumerate(ks)}
        part = lr.to_dict()
        if self.legal is None:
            self.legal = di._empty_legal()
        for key in ("corrected_frames", "failed_frames"):
            self.legal[key] += [frame[j] for j in part[key]]
        for key in ("max_rotation_before", "max_rotation_after", "max_correction"):
            self.legal[key] = max(self.legal[key], part[key])
        for key, count in part["qp_solves"].items():
            self.legal["qp_solves"][key] += count
        self.dropped += [frame[j] for j in dropped]
        if lr.corrected or dropped:
            self.changed = True
            out[rows] = lr.psi_f[1:-1]
        assert lr.theta_in is not None
        return lr.theta_in[1:-1]


def _same_bits(a: np.ndarray, b: np.ndarray) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))


def _compare(mesh: TriMesh, prob: DetailProblem, blocks=(1, 2, 5, None), **options) -> dict:
    """Both streams on ``prob`` with every block size; returns the last legalisation."""
    opts = di.ClosedDetailOptions(**options)
    n = len(prob.connection) - 1
    legal = None
    for b in blocks:
        b = n + 1 if b is None else b
        new = di.ClosedDetailStream(mesh, prob, opts, "closed")
        old = _OldStream(mesh, prob, opts, "closed")
        for k0 in range(0, n + 1, b):
            k1 = min(n + 1, k0 + b)
            _same_bits(new.frames(k0, k1), old.frames(k0, k1))
        rn, ro = new.result(), old.result()
        assert rn.objective == ro.objective, b
        assert rn.legalization == ro.legalization, b  # floats compared exactly
        legal = rn.legalization
    return legal


def _captured(monkeypatch, run) -> list[tuple[TriMesh, DetailProblem]]:
    """The (mesh, problem) pairs of a run's detail stage (connections made arrays)."""
    seen: list[tuple[TriMesh, DetailProblem]] = []
    orig = di.ClosedDetailInterpolator.interpolate

    def spy(self, mesh, problem):
        seen.append((mesh, problem))
        return orig(self, mesh, problem)

    monkeypatch.setattr(di.ClosedDetailInterpolator, "interpolate", spy)
    run()
    monkeypatch.undo()
    out = []
    for mesh, p in seen:
        n1 = len(p.connection)
        conn = np.asarray(p.connection[0:n1], dtype=float)
        off = None if p.offsets is None else np.asarray(p.offsets[0:n1], dtype=float)
        out.append((mesh, DetailProblem(p.times, p.psi_f_start, p.psi_f_end, conn, p.N, off)))
    return out


S0 = (56, 60, 107, 42, 102, 65, 154, 142, 120, 67, 157, 97)
S1 = (100, 75, 88, 136, 115, 147, 122, 50, 19, 12, 130, 76)


def test_stream_equals_the_old_blocks_with_corrections(monkeypatch) -> None:
    """Twelve +1/6 moving on a coarse sphere: frames the legalisation corrects."""
    m = generated("icosphere:2")
    f0 = design_from_indices(m, 6, dict.fromkeys(S0, 1)).field
    f1 = design_from_indices(m, 6, dict.fromkeys(S1, 1)).field
    stages = no_spread(detail_interpolator={"name": "closed"})
    (case,) = _captured(monkeypatch, lambda: interp(m, f0, f1, 10, stages=stages))
    legal = _compare(*case)
    assert legal["corrected_frames"]
    _compare(*case, legalize=False)
    _compare(*case, margin=0.3)


def test_stream_equals_the_old_blocks_with_offsets(monkeypatch) -> None:
    """A ± pair travelling on the torus, and the crowded sphere spread: sub-edge offsets
    in every interior frame, and frames corrected with them."""
    from polarinterp.run import run_config
    from tests.test_stream_run import torus_config

    cases = _captured(monkeypatch, lambda: run_config(torus_config(10)))
    m = generated("icosphere:2")
    f0 = design_from_indices(m, 6, dict.fromkeys(S0, 1)).field
    f1 = design_from_indices(m, 6, dict.fromkeys(S1, 1)).field
    stages = {"detail_interpolator": {"name": "closed"}}  # spread: offsets and corrections
    cases += _captured(monkeypatch, lambda: interp(m, f0, f1, 10, stages=stages))
    assert len(cases) == 2 and all(p.offsets is not None for _, p in cases)
    for case in cases:
        assert _compare(*case)["corrected_frames"]
        _compare(*case, legalize=False)


@pytest.mark.parametrize("illegal", [False, True])
def test_stream_equals_the_old_blocks_with_dropped_and_failed_frames(
    monkeypatch, illegal: bool
) -> None:
    """Offsets dropped (patches of one ring), and with ``illegal`` a frame whose vertex
    holonomy no bound carries: failed with its offset and without."""
    monkeypatch.setattr(
        di, "legalize_with_offsets", functools.partial(subedge.legalize_with_offsets, rings=(1,))
    )
    m, g, off = _offset_case()
    if illegal:
        g = g.copy()
        g[3, :6] = 3.0
    n = g.shape[0] - 1
    prob = DetailProblem(np.arange(n + 1) / n, off[0], off[n], g, 4, off)
    legal = _compare(m, prob)
    assert legal["sub_edge_dropped"]
    assert bool(legal["failed_frames"]) == illegal
    prob = DetailProblem(np.arange(n + 1) / n, off[0], off[n], g, 4, None)
    legal = _compare(m, prob)
    assert bool(legal["failed_frames"]) == illegal


def test_legalize_with_offsets_takes_the_callers_rotations() -> None:
    """``theta_in`` given: the same result as without it; ``connection`` may then be
    ``None`` (no offsets), and is asked for where it would be read."""
    from polarinterp.errors import InputError
    from polarinterp.numerics.legalize import legalize_detail

    m, g, off = _offset_case()
    th = interior_rotation(m, g, off)
    ref, dropped = subedge.legalize_with_offsets(m, 4, g, off, None, rings=(1,))
    got, d2 = subedge.legalize_with_offsets(m, 4, None, off, None, rings=(1,),
                                            theta_in=th.copy())  # fmt: skip
    assert dropped == d2 == [] and got.to_dict() == ref.to_dict()
    _same_bits(got.psi_f, ref.psi_f)
    _same_bits(got.theta_in, ref.theta_in)
    with pytest.raises(InputError, match="connection"):
        subedge.legalize_with_offsets(m, 4, None, off, off, theta_in=th.copy())
    with pytest.raises(InputError, match="connection"):
        subedge.legalize_with_offsets(m, 4, None, off, None)
    with pytest.raises(InputError, match="connection"):
        legalize_detail(m, 4, None, off)


def test_a_zero_offset_row_is_the_optimum_itself(monkeypatch) -> None:
    """Offsets whose row is zero leave that frame's optimum as it is (the earlier code
    re-centred it, moving it by rounding): all-zero offsets are no offsets, bit for bit,
    in both the stream and the whole solve; mixed rows agree with the earlier code to
    rounding, and the zero rows are those of the run without offsets."""
    from polarinterp.run import run_config
    from tests.test_stream_run import torus_config

    ((m, p),) = _captured(monkeypatch, lambda: run_config(torus_config(10)))
    n = len(p.connection) - 1
    off = np.array(p.offsets, copy=True)
    off[3] = off[6] = 0.0
    mixed = DetailProblem(p.times, p.psi_f_start, p.psi_f_end, p.connection, p.N, off)
    none = DetailProblem(p.times, p.psi_f_start, p.psi_f_end, p.connection, p.N, None)
    zero = DetailProblem(p.times, p.psi_f_start, p.psi_f_end, p.connection, p.N,
                         np.zeros_like(off))  # fmt: skip
    for legalize in (False, True):
        opts = di.ClosedDetailOptions(legalize=legalize)
        whole = {k: di.ClosedDetailInterpolator(opts).interpolate(m, q)
                 for k, q in (("mixed", mixed), ("none", none), ("zero", zero))}  # fmt: skip
        _same_bits(whole["zero"].psi_f, whole["none"].psi_f)
        assert whole["zero"].objective == whole["none"].objective
        assert whole["zero"].legalization == whole["none"].legalization
        for b in (1, 4, n + 1):
            got = {}
            for key, q in (("mixed", mixed), ("none", none), ("zero", zero), ("old", mixed)):
                cls = _OldStream if key == "old" else di.ClosedDetailStream
                st = cls(m, q, opts, "closed")
                rows = [st.frames(k0, min(n + 1, k0 + b)) for k0 in range(0, n + 1, b)]
                got[key] = (np.concatenate(rows), st.result())
            _same_bits(got["zero"][0], got["none"][0])
            assert got["zero"][1].objective == got["none"][1].objective
            assert got["zero"][1].legalization == got["none"][1].legalization
            assert np.abs(got["mixed"][0] - got["old"][0]).max() < 1e-12
            assert got["mixed"][1].objective == pytest.approx(got["old"][1].objective, rel=1e-12)
            assert np.abs(got["mixed"][0] - whole["mixed"].psi_f).max() < 1e-10
            if not legalize:  # the zero rows: the optimum's own values
                _same_bits(got["mixed"][0][[3, 6]], got["none"][0][[3, 6]])


def test_legalisation_corrects_exactly_the_frames_over_their_bounds() -> None:
    """Frames under ``(1 − margin) π/N`` everywhere are passed over without the edge by
    edge comparison; a frame over it only where a keyframe raised the bound is not
    corrected; one over its bound on one edge is."""
    from polarinterp.numerics.legalize import legalize_detail

    m = TriMesh.builtin("torus:24")
    lim, e0, e1 = np.pi / 4, 10, 200
    g = np.zeros((5, m.n_edges))
    g[0, e1] = 0.97 * lim  # keyframe: the bound on e1 is raised to 0.97 π/N
    g[1, e0] = 0.96 * lim  # over 0.95: corrected
    g[2, e0] = 0.94 * lim  # under every bound
    g[3, e1] = 0.965 * lim  # over 0.95 but under e1's raised bound
    psi = np.zeros((5, m.n_faces))
    res = legalize_detail(m, 4, g, psi, margin=0.05)
    assert res.corrected == [1] and res.failed == []
    th = interior_rotation(m, g, res.psi_f)
    assert np.abs(th[1]).max() <= 0.95 * lim + 1e-6
    _same_bits(res.psi_f[[0, 2, 3, 4]], psi[[0, 2, 3, 4]])
    assert res.max_excess_before == pytest.approx(0.965)


def test_a_run_without_sub_edge_flow_hands_no_offsets(monkeypatch) -> None:
    """Keyframes without singularities on the torus: nothing travels, the runner gives
    eq. 8 no offsets (they would all be zero), and the result is that of zero offsets."""
    from polarinterp.config.load import parse_config
    from polarinterp.run import run_config

    cfg = parse_config({
        "mesh": "torus:24", "N": 1, "frames": 6,
        "keyframes": [{"design": {"method": "smoothest"}},
                      {"design": {"method": "smoothest",
                                  "constraints": [{"face": 0, "angle": 1.5707963267948966}]}}],
        "backends": {"poisson": "scipy-direct", "geodesic": "heat"},
    }, source="<torus>")  # fmt: skip
    ((m, p),) = _captured(monkeypatch, lambda: run_config(cfg))
    assert p.offsets is None
    zero = DetailProblem(p.times, p.psi_f_start, p.psi_f_end, p.connection, p.N,
                         np.zeros((len(p.connection), m.n_faces)))  # fmt: skip
    a = di.ClosedDetailInterpolator().interpolate(m, p)
    b = di.ClosedDetailInterpolator().interpolate(m, zero)
    _same_bits(a.psi_f, b.psi_f)
    assert a.objective == b.objective and a.legalization == b.legalization


@pytest.mark.parametrize(("spec", "margin"), [("torus:24", 0.9), ("annulus:8", 0.97)])
def test_frames_whose_connection_repeats_share_one_solve(monkeypatch, spec, margin) -> None:
    """Runs of bit-identical consecutive connections (frames where nothing moves) are
    solved once, across blocks too; the detail functions, objective and legalisation
    agree with one solve per frame to rounding."""
    from polarinterp.field import decompose
    from polarinterp.mesh.factor import PinnedFactor
    from polarinterp.numerics.connection import smooth_connection
    from tests.pipeline_helpers import smoothest_pair

    m, f0, f1 = smoothest_pair(spec, 2)
    p0, p1 = decompose(m, f0), decompose(m, f1)
    n = 12
    hold = np.array([0, 3, 3, 3, 3, 5, 5, 8, 9, 9, 9, 9, 12]) / n  # runs of equal frames
    psi_v = (1 - hold)[:, None] * p0.psi_v + hold[:, None] * p1.psi_v
    alpha = (1 - hold)[:, None] * p0.alpha + hold[:, None] * p1.alpha
    g = smooth_connection(m, psi_v, alpha)
    prob = DetailProblem(np.arange(n + 1) / n, p0.psi_f, p1.psi_f, g, 2, None)
    columns: list[int] = []
    orig = PinnedFactor.solve

    def counted(self, b, refine=None):
        if self is m.face_laplacian_factor:
            columns.append(1 if np.ndim(b) == 1 else np.shape(b)[1])
        return orig(self, b, refine)

    monkeypatch.setattr(PinnedFactor, "solve", counted)
    opts = di.ClosedDetailOptions(margin=margin)  # some frames corrected
    ref = _OldStream(m, prob, opts, "closed")
    want = np.concatenate([ref.frames(0, n + 1)])
    want_res = ref.result()
    assert want_res.legalization["corrected_frames"]
    for b in (1, 2, 5, n + 1):
        columns.clear()
        st = di.ClosedDetailStream(m, prob, opts, "closed")
        got = np.concatenate([st.frames(k0, min(n + 1, k0 + b)) for k0 in range(0, n + 1, b)])
        res = st.result()
        # the ends' two columns, then one per run of interior frames (3, 5, 8, 9)
        assert sum(columns) == 2 + 4, (b, columns)
        assert np.abs(got - want).max() < 1e-12
        assert res.objective == pytest.approx(want_res.objective, rel=1e-12, abs=1e-15)
        assert res.legalization["corrected_frames"] == want_res.legalization["corrected_frames"]
    whole = di.ClosedDetailInterpolator(opts).interpolate(m, prob)
    assert np.abs(whole.psi_f - want).max() < 1e-12
    assert whole.legalization["corrected_frames"] == want_res.legalization["corrected_frames"]
