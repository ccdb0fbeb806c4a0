r"""The per-frame part of a segment: detail → reconstruction → synchronisation → frames.

After the whole-segment stages (matching … generator solver: arrays of ``(n+1, |V|)``
and ``(n+1, 2g)`` at most), a segment's frames are produced in blocks of
``plan.block`` consecutive frames, in two passes:

1. per block: the detail functions (eq. 8; :meth:`DetailInterpolator.interpolate
   <polarinterp.stages.DetailInterpolator.interpolate>` when one block holds the whole
   segment, else its :meth:`~polarinterp.stages.DetailInterpolator.stream`), the
   reconstruction (§9, one :class:`~polarinterp.stages.ReconstructionProblem` per
   block), the power forms (the unit vectors' ``N``-th powers,
   :func:`~polarinterp.numerics.power_forms.vector_power_forms`: no second complex
   exponential) and their links :math:`c_k = \langle w^k, w^{k-1}\rangle`
   (:func:`~polarinterp.numerics.power_forms.chain_links`: the synchronisation needs
   nothing else); the reconstructed angles go to a :class:`~polarinterp.run.frames.PhiStore`
   (memory, or a scratch file when streaming);
2. the synchronisation (eq. 9) on the chain of links, then per block: the rotated final
   angles (the keyframes exactly at the ends), the magnitudes (one
   :class:`~polarinterp.stages.MagnitudeProblem` per block, its times the block's between
   the segment's ends ``0`` and ``1``, whose rows are dropped: an interpolator that writes
   the keyframes into its first and last rows stays right) and the sinks (metrics,
   output files, memory).

With one block the stage calls and their arithmetic are exactly those of a whole-array
run. With several, no ``(n+1, |F|)`` or ``(n+1, |E|)`` array exists unless ``plan.keep``
(the Python API's per-frame stage results) asks for it; the results agree with the
one-block run to rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from polarinterp.field import NRoSyField
from polarinterp.mesh import TriMesh
from polarinterp.run.contracts import check_array
from polarinterp.run.frames import PhiStore
from polarinterp.run.timing import Clock

__all__ = ["BYTES_PER_FACE_FRAME", "FRAME_BLOCK_BYTES", "FramePlan", "auto_block", "frame_pass"]

#: Working memory of the per-frame pass per face and frame of a block (bytes; the
#: connection, detail, reconstruction, power form, angles, magnitudes and vectors of a
#: frame, float64/complex128, with their temporaries).
BYTES_PER_FACE_FRAME = 160
#: Target working memory of one block of frames (bytes): 256 MiB.
FRAME_BLOCK_BYTES = 256 << 20
#: Frames per block below which a block may grow up to :data:`FRAME_BLOCK_MAX_BYTES`.
MIN_FRAME_BLOCK = 4
#: Working memory a block of :data:`MIN_FRAME_BLOCK` frames may take (bytes): 1 GiB.
FRAME_BLOCK_MAX_BYTES = 1 << 30


def auto_block(n_faces: int) -> int:
    """Frames per block (≥ 1).

    :data:`FRAME_BLOCK_BYTES` / (:data:`BYTES_PER_FACE_FRAME`·|F|), but at least
    :data:`MIN_FRAME_BLOCK` frames while they fit in :data:`FRAME_BLOCK_MAX_BYTES`
    (4 frames up to 1.6M faces): every block's stage calls carry a fixed part — the
    detail interpolator legalises each block stacked with the two keyframes, so one
    frame per block legalises three — which a block of one frame pays per frame.
    """
    per_frame = BYTES_PER_FACE_FRAME * max(int(n_faces), 1)
    floor = min(MIN_FRAME_BLOCK, FRAME_BLOCK_MAX_BYTES // per_frame)
    return max(1, FRAME_BLOCK_BYTES // per_frame, floor)


@dataclass(frozen=True)
class FramePlan:
    """How a run produces its frames.

    Attributes
    ----------
    block : int
        Frames per block (>= 1).
    keep : bool
        Keep the per-frame stage results (``psi_f``, reconstructed vectors, magnitudes)
        whole in ``Segment.stages`` (the Python API); else only their summaries.
    scratch : Path or None
        Directory for the reconstructed angles between the two passes when a segment
        needs several blocks (``None``: memory).
    """

    block: int
    keep: bool = True
    scratch: Path | None = None


#: Largest ``| |v|² − 1 |`` of a reconstructed frame whose power forms are ``v^N``.
UNIT_TOL = 1e-12


def _unit(v: np.ndarray) -> bool:
    """Whether every entry of the complex ``v`` (``(|F|,)`` or a block ``(k, |F|)``) is of
    modulus 1 to :data:`UNIT_TOL`."""
    m2 = np.square(v.real) + np.square(v.imag)
    return bool(np.abs(m2 - 1.0).max(initial=0.0) <= UNIT_TOL)


def frame_pass(
    call: Any,
    mesh: TriMesh,
    s: int,
    f0: NRoSyField,
    f1: NRoSyField,
    p0: Any,
    first: int,
    conn: Any,
    dprob: Any,
    plan: FramePlan,
    sinks: list[Any],
    clock: Clock,
    cut: Sequence[int] = (),
) -> dict[str, Any]:
    """Frames ``first .. first + n`` of segment ``s`` into ``sinks`` (see the module notes).

    Parameters
    ----------
    call : the runner's stage caller
    mesh : TriMesh
    s : int
        Segment number.
    f0, f1 : NRoSyField
        The segment's keyframes.
    p0 : PolarKeyframe
        Its first keyframe's decomposition (the anchor face).
    first : int
        Global number of the segment's frame 0; sinks get global numbers, and a segment
        after the first skips its frame 0 (the previous one's last).
    conn : ndarray or FrameArray, (n+1, |E|)
        The smooth connection.
    dprob : DetailProblem
    plan : FramePlan
    sinks : list of FrameSink
    clock : Clock
    cut : sequence of int
        Steps ``k → k+1`` (segment frames) of forced generator changes, where the field
        jumps anyway (the runner's :func:`forced_steps`). Eq. 9 leaves out the link of
        one of them, the weakest (``|c_k|`` smallest: the largest jump; the first on
        ties): linked, the chain spread the rotation the jump leaves over every other
        step, and more of it the more frames there are (the total variation grew with
        ``n``); with one link out, every other step keeps its own link's rotation and
        that one takes the rest. One only: two would leave the frames between them
        without a fixed end, their rotation arbitrary.

    Returns
    -------
    dict
        ``detail_interpolator``, ``reconstructor``, ``synchronizer``,
        ``magnitude_interpolator`` (stage results; per-frame arrays only with
        ``plan.keep``) and ``reproduction_error``.
    """
    from polarinterp.numerics.power_forms import (
        chain_links,
        chain_matrix,
        end_rotation,
        face_weights,
        unit_power_forms,
        vector_power_forms,
    )
    from polarinterp.stages import (
        FrameVectors,
        MagnitudeProblem,
        MagnitudeSequence,
        ReconstructionProblem,
        SynchronizationProblem,
    )
    from polarinterp.stages.detail_interpolator import SequenceStream

    N, nF = f0.N, mesh.n_faces
    n = len(conn) - 1
    times = np.asarray(dprob.times, dtype=float)
    whole = plan.block >= n + 1
    blocks = [(k, min(n + 1, k + plan.block)) for k in range(0, n + 1, plan.block)]
    det_whole = None
    streams = hasattr(call.stages["detail_interpolator"], "stream")  # a DetailInterpolator
    if whole or not streams:
        det_whole = call("detail_interpolator", "interpolate", mesh, dprob, segment=s,
                         quiet=not whole)  # fmt: skip
        stream = SequenceStream(det_whole)
    else:
        stream = call("detail_interpolator", "stream", mesh, dprob, segment=s, quiet=True)
    weights = getattr(call.stages["synchronizer"].options, "weights", "uniform")
    wf = face_weights(mesh, weights)
    scratch = None if whole or plan.scratch is None else plan.scratch / f".phi-{s}.scratch"
    phi_store = PhiStore(n + 1, nF, scratch)
    keep_psi = np.empty((n + 1, nF)) if plan.keep and not whole else None
    keep_vec = np.empty((n + 1, nF), dtype=complex) if plan.keep and not whole else None
    residual = np.zeros(n + 1)
    links: list[np.ndarray] = []
    w_prev = None
    z0 = zn = 1.0 + 0j
    rec_whole = None
    try:
        # pass 1: detail, reconstruction, power-form links
        call.progress.frame("reconstruction", first, call.n_frames)
        for k0, k1 in blocks:
            with clock("runner.connection"):
                g = conn[k0:k1]
            if whole:
                assert det_whole is not None and det_whole.psi_f is not None
                psi = np.asarray(det_whole.psi_f, dtype=float)
            else:
                psi = call.run("detail_interpolator", stream.frames, k0, k1, segment=s)
                plugin = not call.builtin("detail_interpolator")
                check_array(call.label("detail_interpolator"), f"frames({k0}, {k1})", psi,
                            (k1 - k0, nF), finite=plugin)  # fmt: skip
            rprob = ReconstructionProblem(N, g, psi, int(p0.anchor_face))
            rec = call("reconstructor", "reconstruct", mesh, rprob, segment=s, quiet=not whole)
            if whole:
                rec_whole = rec
            with clock("runner.power_forms"):
                vec = np.asarray(rec.vectors)
                phi = phi_store.rows(k0, k1)
                np.arctan2(vec.imag, vec.real, out=phi)  # np.angle(vec), in place
                residual[k0:k1] = np.asarray(rec.residual, dtype=float)
                unit = _unit(vec)  # every row: a plugin's reconstructor may not give units
                if unit and N == 1 and wf is None and vec.dtype == np.complex128:
                    W = vec  # v¹ unweighted: v itself (W is only read below), no copy
                elif unit:  # v^N: no second exponential
                    W = vector_power_forms(wf, N, vec)
                else:  # not unit vectors after all: the power forms of their angles
                    W = unit_power_forms(wf, N, phi)
                del vec
                if k0 == 0:
                    z0 = end_rotation(W[0], wf, N, f0.angles)
                if k1 == n + 1:
                    zn = end_rotation(W[-1], wf, N, f1.angles)
                links.append(chain_links(W, w_prev))
                w_prev = W[-1].copy()
                del W
                phi_store.write(k0, phi)
            if keep_psi is not None and keep_vec is not None:
                with clock("runner.frames"):  # the frames a caller keeps
                    keep_psi[k0:k1], keep_vec[k0:k1] = psi, rec.vectors
            del g, psi, rec, phi
            call.progress.frame("reconstruction", first + k1 - 1, call.n_frames)
        det = det_whole if whole else call.run("detail_interpolator", stream.result, segment=s)
        if not whole:
            call.done("detail_interpolator", s)
            call.done("reconstructor", s)
        # eq. 9 on the chain
        with clock("runner.power_forms"):
            c = np.concatenate(links) if len(links) > 1 else links[0]
            if len(cut):  # one link: every piece of the chain keeps a fixed end
                k = int(min(cut, key=lambda j: (abs(c[j]), j)))
                c = c.copy()
                c[k] = 0.0
            sprob = SynchronizationProblem(
                chain_matrix(c),
                np.array([0, n], dtype=np.int64),
                np.array([z0, zn], dtype=np.complex128),
            )
        sync = call("synchronizer", "synchronize", sprob, segment=s)
        gamma = np.angle(np.asarray(sync.z))
        # pass 2: final angles, magnitudes, sinks
        err = 0.0
        mags_whole = None
        for k0, k1 in blocks:
            with clock("runner.frames"):
                angles = phi_store.read(k0, k1)
                angles += gamma[k0:k1, None] / N
                for k, f, row in ((0, f0, 0), (n, f1, -1)):
                    if k0 <= k < k1:
                        d = np.angle(np.exp(1j * N * (angles[row] - f.angles)))
                        err = max(err, float(np.abs(d).max()) / N)
                        angles[row] = f.angles  # the keyframes themselves, exactly
            if whole:
                mprob = MagnitudeProblem(times, f0.magnitudes, f1.magnitudes)
            else:  # the block's times between the segment's ends (module notes)
                tb = np.concatenate([times[:1], times[k0:k1], times[-1:]])
                mprob = MagnitudeProblem(tb, f0.magnitudes, f1.magnitudes)
            mag = call("magnitude_interpolator", "interpolate", mesh, mprob, segment=s,
                       quiet=not whole)  # fmt: skip
            mags = np.asarray(mag.magnitudes, dtype=float)
            if not whole:
                mags = mags[1:-1]
            if whole:
                mags_whole = mag
            elif plan.keep:
                if mags_whole is None:
                    mags_whole = np.empty((n + 1, nF))
                mags_whole[k0:k1] = mags
            skip = 1 if (first > 0 and k0 == 0) else 0
            for sink in sinks:
                with clock(sink.label):
                    sink.put(first + k0 + skip, angles[skip:], mags[skip:])
            call.progress.frame("frames", first + k1 - 1, call.n_frames)
        if not whole:
            call.done("magnitude_interpolator", s)
    finally:
        phi_store.close()
    if whole and plan.keep:
        rec_out, mag_out = rec_whole, mags_whole
    elif plan.keep:
        det = replace(det, psi_f=keep_psi)
        rec_out = FrameVectors(vectors=keep_vec, residual=residual)
        mag_out = MagnitudeSequence(magnitudes=mags_whole)
    else:  # summaries only: the frames went to the sinks
        det = replace(det, psi_f=None)
        rec_out = FrameVectors(vectors=None, residual=residual)
        mag_out = MagnitudeSequence(magnitudes=None)
    return {
        "detail_interpolator": det,
        "reconstructor": rec_out,
        "synchronizer": sync,
        "magnitude_interpolator": mag_out,
        "reproduction_error": err,
    }
