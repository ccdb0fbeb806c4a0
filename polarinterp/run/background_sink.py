"""A frame sink whose writing runs on a background thread, in order.

A streamed run writes every block of final frames to ``field.npz`` (and
``frames/*.rawfield``) as it comes (:mod:`polarinterp.run.streamed`). Writing is the
frames' unit vectors (``cos``/``sin`` of the angles, numpy loops that release the GIL)
and the file's ``write`` calls (which release it too), so it can run on a second core
while the next block is reconstructed, synchronised and measured. Measured on the
``configs/large.yaml`` torus, the whole command in line / with the writer thread: 1M faces
× 200 frames 138.8 / 117.7 s (``field.npz`` waited for: 23.6 / 11.7 s), × 50 frames
53.8 / 48.9 s; 100k faces × 200 frames 10.6–12.7 / 8.4–10.3 s; 100k × 50 (122 MB of
vectors) a median of 4.39 / 4.62 s over 8 interleaved pairs — no gain there, where the
writing is 0.1–0.3 s and the hand-offs and two busy cores cost as much. So a run writes
on the thread only from :data:`BACKGROUND_MIN_BYTES` of vectors on
(:func:`write_in_background`).

:class:`BackgroundSink` wraps a sink: :meth:`~BackgroundSink.put` hands the block to one
worker thread through a queue of :data:`QUEUE_BLOCKS` blocks (so at most that many plus
the one being written are held: the memory of a few blocks, not of the run), and returns;
the worker calls the wrapped sink's ``put`` in the order received. An error in the
worker is raised in the caller at its next :meth:`~BackgroundSink.put` or at
:meth:`~BackgroundSink.close`; nothing more is written after it. The bytes written are
the same as in line. The arrays handed over must not be modified afterwards (the frame
pass hands every block over in fresh arrays). Up to three blocks are alive at once: the
one being written, one queued, and the caller's while its :meth:`~BackgroundSink.put`
waits — about a fifth more than the frame pass's working memory of one block.

Only ``field.npz`` is written this way: ``frames/*.rawfield`` is text formatted by
``numpy.savetxt`` in Python, which holds the GIL, so a thread would only compete with
the run for it (measured: 25.6k faces × 101 frames with rawfields, 7.7–8.1 s with both
in line, 7.5–7.6 s with both on threads, where the ``field.npz`` waits grew from 0.13 s
to 1.2–1.4 s as the two threads competed: kept in line, one thread fewer to stop).

In ``report.json`` the sink's time (``timings.output.field.npz``) is what the run waited
for it: handing a block over (longer when the queue is full, i.e. when writing is the
slower side) and, at :meth:`~BackgroundSink.close`, the writing still to do.
"""

from __future__ import annotations

import contextvars
import queue
import threading
from typing import Any

import numpy as np

__all__ = ["BACKGROUND_MIN_BYTES", "QUEUE_BLOCKS", "BackgroundSink", "write_in_background"]

#: Blocks waiting for the worker at most (a full queue makes ``put`` wait).
QUEUE_BLOCKS = 1

#: Bytes of ``field.npz`` vectors from which a run writes on the thread (module notes).
BACKGROUND_MIN_BYTES = 256 << 20


def write_in_background(n_frames: int, n_faces: int, itemsize: int) -> bool:
    """Whether a run's ``(n_frames, n_faces, 3)`` vectors of ``itemsize`` bytes are
    written on the thread (:data:`BACKGROUND_MIN_BYTES`)."""
    return n_frames * n_faces * 3 * itemsize >= BACKGROUND_MIN_BYTES

_STOP = object()

#: Seconds the idle worker waits for a block before it looks whether it was cancelled.
_POLL = 0.1


class BackgroundSink:
    """``sink.put`` on one background thread, in order (see the module notes).

    Parameters
    ----------
    sink : FrameSink
        With ``label``, ``put(k, angles, magnitudes)``, ``close()`` and optionally
        ``abort()``.

    Notes
    -----
    :meth:`abort` never overlaps a write: the wrapped sink is aborted by the worker once
    it is done with the block in hand, or by the caller once the worker has ended —
    whichever comes first, once. The worker ends once cancelled even when no stop reaches
    its queue (it looks every :data:`_POLL` seconds while idle), so an interrupt anywhere
    in :meth:`close` or :meth:`abort` still leaves the sink aborted, and the worker ends.
    The worker runs in a copy of the creating thread's context (``numpy.errstate`` and
    other context variables apply to the writing as they would in line).
    """

    def __init__(self, sink: Any) -> None:
        self.sink = sink
        self.label: str = sink.label
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=QUEUE_BLOCKS)
        self._error: BaseException | None = None
        self._abort_error: BaseException | None = None
        self._cancelled = False
        self._stop_sent = False
        self._sink_aborted = False
        self._abort_lock = threading.Lock()
        self._thread = threading.Thread(
            target=contextvars.copy_context().run, args=(self._work,),
            name=f"polarinterp-writer:{self.label}", daemon=True,
        )  # fmt: skip
        self._thread.start()

    def _work(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=_POLL)
            except queue.Empty:
                if self._cancelled:  # aborted, and no stop came (an interrupted abort)
                    break
                continue
            if item is _STOP:
                break
            if self._error is not None or self._cancelled:
                continue  # failed or aborted: take the rest off the queue, write nothing
            try:
                self.sink.put(*item)
            except BaseException as exc:  # raised in the caller (put / close)
                self._error = exc
        if self._cancelled:
            self._abort_sink()

    def _abort_sink(self) -> None:
        with self._abort_lock:
            if self._sink_aborted:
                return
            self._sink_aborted = True
        abort = getattr(self.sink, "abort", None)
        if callable(abort):
            try:
                abort()
            except BaseException as exc:  # raised by abort() in the caller
                self._abort_error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def put(self, k: int, angles: np.ndarray, magnitudes: np.ndarray) -> None:
        """Hand frames ``k ..`` to the worker (waits while the queue is full)."""
        self._raise()
        self._queue.put((k, angles, magnitudes))

    def close(self) -> None:
        """Wait for the writing still to do, then close the sink; its error, if any."""
        if not self._stop_sent:
            self._stop_sent = True
            self._queue.put(_STOP)
        self._thread.join()
        self._raise()
        self.sink.close()

    def abort(self) -> None:
        """Drop the blocks not yet written, let the worker finish the one in hand, and
        abort the sink (its error, if any, is raised)."""
        self._cancelled = True
        while True:  # only this thread puts: once empty, the stop fits
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        self._queue.put_nowait(_STOP)
        self._thread.join()
        self._abort_sink()  # the worker's, unless it ended before it saw the cancel
        if self._abort_error is not None:
            raise self._abort_error

    def __getattr__(self, name: str) -> Any:  # the sink's own attributes (``written`` …)
        if name == "sink":
            raise AttributeError(name)
        return getattr(self.sink, name)
