"""Eq. 8's whole solve forms every frame's rotations once (against the code it replaced).

:func:`~polarinterp.plugins.detail_interpolator.detail_sequence` now computes the
rotations ``θ = g + d1ᵀψ_f`` on the interior edges once at the optimum, replaces the
rows the offsets move, hands them to the legalisation and takes eq. 8's objective from
the rotations it hands back. ``_old_sequence`` keeps the earlier body verbatim (the
objective by a product over every frame, twice, and the legalisation's own rotations):
the detail functions and the legalisation reports must be the same bits, the
objectives the same to rounding, on problems with offsets, corrected frames, dropped
offsets and failed frames.
"""

from __future__ import annotations

import functools

import numpy as np
import polarinterp.plugins.detail_interpolator as di
import pytest

from polarinterp.errors import InputError
from polarinterp.field.design import design_from_indices
from polarinterp.numerics import subedge
from polarinterp.stages import DetailProblem
from tests.meshes import generated
from tests.pipeline_helpers import interp, no_spread
from tests.test_detail_stream_equivalence import S0, S1, _captured, _offset_case, _same_bits


def _old_objective(mesh, connection, psi_f, chunk=64):
    ii = np.flatnonzero(mesh.interior_edges)
    d1T = mesh.d1.T.tocsr()[ii]
    total, prev = 0.0, None
    for k0 in range(0, psi_f.shape[0], chunk):
        k1 = min(k0 + chunk, psi_f.shape[0])
        th = np.asarray(d1T @ psi_f[k0:k1].T) + connection[k0:k1, ii].T
        if prev is not None:
            total += float(((th[:, 0] - prev) ** 2).sum())
        total += float((np.diff(th, axis=1) ** 2).sum())
        prev = th[:, -1].copy()
    return 0.5 * total


def _old_sequence(mesh, problem, options):
    """The earlier ``detail_sequence`` of ``closed``, verbatim (``legalize_with_offsets``
    looked up in the module at call time, so that a test's patch reaches both)."""
    g = np.asarray(problem.connection, dtype=float)
    psi_f0 = np.asarray(problem.psi_f_start, dtype=float)
    psi_f1 = np.asarray(problem.psi_f_end, dtype=float)
    n = g.shape[0] - 1
    out = np.empty((n + 1, mesh.n_faces))
    out[0], out[n] = psi_f0, psi_f1
    if n >= 2:
        beta = di._solve_runs(mesh, g)
        k = np.arange(n + 1) / n
        e0, e1 = di._reduced(mesh, psi_f0), di._reduced(mesh, psi_f1)
        phi = np.outer(beta[:, 0] + e0, 1 - k) + np.outer(beta[:, n] + e1, k)
        full = (phi - beta)[:, 1:n][mesh.face_group].T
        out[1:n] = full - full.mean(axis=1, keepdims=True)
    optimum = _old_objective(mesh, g, out)
    objective = optimum
    offsets = None if problem.offsets is None else np.asarray(problem.offsets, dtype=float)
    if n >= 2 and offsets is not None:
        moved = 1 + np.flatnonzero(np.any(offsets[1:n] != 0.0, axis=1))
        if moved.size:
            full = out[moved] + offsets[moved]
            out[moved] = full - full.mean(axis=1, keepdims=True)
            objective = None
        else:
            offsets = None
    legal = None
    if options.legalize:
        lr, dropped = di.legalize_with_offsets(
            mesh, int(problem.N), g, out, offsets, margin=options.margin
        )
        legal = lr.to_dict()
        if dropped:
            legal["sub_edge_dropped"] = [int(k) for k in dropped]
        if lr.corrected or dropped:
            legal["objective_before"] = optimum
            out = lr.psi_f
            objective = None
    if objective is None:
        objective = _old_objective(mesh, g, out)
    return out, objective, legal


def _compare(mesh, prob, **options) -> dict | None:
    """Both on ``prob``; returns the legalisation report."""
    opts = di.ClosedDetailOptions(**options)
    new = di.ClosedDetailInterpolator(opts).interpolate(mesh, prob)
    out, objective, legal = _old_sequence(mesh, prob, opts)
    _same_bits(new.psi_f, out)
    assert new.objective == pytest.approx(objective, rel=1e-12, abs=1e-14)
    if legal is not None and "objective_before" in legal:
        got = dict(new.legalization)
        assert got.pop("objective_before") == pytest.approx(
            legal.pop("objective_before"), rel=1e-12, abs=1e-14)  # fmt: skip
        assert got == legal  # floats compared exactly
    else:
        assert new.legalization == legal
    return new.legalization


def test_whole_solve_equals_the_old_code_with_corrections(monkeypatch) -> None:
    """Twelve +1/6 moving on a coarse sphere (corrected frames; no offsets), with and
    without the legalisation."""
    m = generated("icosphere:2")
    f0 = design_from_indices(m, 6, dict.fromkeys(S0, 1)).field
    f1 = design_from_indices(m, 6, dict.fromkeys(S1, 1)).field
    stages = no_spread(detail_interpolator={"name": "closed"})
    (case,) = _captured(monkeypatch, lambda: interp(m, f0, f1, 10, stages=stages))
    assert _compare(*case)["corrected_frames"]
    assert _compare(*case, legalize=False) is None
    _compare(*case, margin=0.3)


def test_whole_solve_equals_the_old_code_with_offsets(monkeypatch) -> None:
    """A ± pair on the torus and the crowded sphere spread: offsets in every interior
    frame, corrected with them."""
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
def test_whole_solve_equals_the_old_code_with_dropped_and_failed_frames(
    monkeypatch, illegal: bool
) -> None:
    """Offsets dropped (patches of one ring), and with ``illegal`` a frame that fails."""
    monkeypatch.setattr(
        di, "legalize_with_offsets", functools.partial(subedge.legalize_with_offsets, rings=(1,))
    )
    m, g, off = _offset_case()
    if illegal:
        g = g.copy()
        g[3, :6] = 3.0
    n = g.shape[0] - 1
    legal = _compare(m, DetailProblem(np.arange(n + 1) / n, off[0], off[n], g, 4, off))
    assert legal["sub_edge_dropped"]
    assert bool(legal["failed_frames"]) == illegal
    legal = _compare(m, DetailProblem(np.arange(n + 1) / n, off[0], off[n], g, 4, None))
    assert bool(legal["failed_frames"]) == illegal


def test_whole_solve_objective_is_eq8_of_what_it_returns() -> None:
    """The objective recomputed from the returned detail functions (offsets added, one
    dropped, frames corrected); ``objective_before`` that of the optimum; bad offsets
    refused."""
    m, g, off = _offset_case()
    g = g.copy()
    g[1, m.interior_edges] = 0.9 * np.pi / 4  # over the bound everywhere: corrected
    n = g.shape[0] - 1
    prob = DetailProblem(np.arange(n + 1) / n, off[0], off[n], g, 4, off)
    res = di.ClosedDetailInterpolator().interpolate(m, prob)
    assert res.legalization["sub_edge_dropped"] == [2]
    assert 1 in res.legalization["corrected_frames"]
    assert res.objective == pytest.approx(_old_objective(m, g, res.psi_f), rel=1e-12)
    opt = di.ClosedDetailInterpolator(di.ClosedDetailOptions(legalize=False)).interpolate(
        m, DetailProblem(prob.times, off[0], off[n], g, 4, None))  # fmt: skip
    assert res.legalization["objective_before"] == pytest.approx(opt.objective, rel=1e-12)
    with pytest.raises(InputError, match="offsets must be"):
        di.ClosedDetailInterpolator().interpolate(
            m, DetailProblem(prob.times, off[0], off[n], g, 4, off[:, :-1]))  # fmt: skip
