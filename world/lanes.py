"""Two lanes for the world's per-agent kernels: the calling thread and one helper thread.

While the world senses, the agent hosts wait for their senses, so the machine's second core is
idle; the per-agent kernels (sonar beams, nearest bodies, sense packing) compile with
``nogil=True`` and treat each agent on its own, so a helper thread can run one on some agents
while the caller runs it on the others, with the same result bit for bit.

:func:`share` cuts ``count`` items into pieces; the caller takes pieces from the front, the
helper from the back. A helper that has not woken gets no piece (the caller does them all, as
it would alone); a helper caught mid-piece (the scheduler gave its core to another process) is
waited for about as long as a piece takes the caller, then the caller does that piece itself.
So a piece may run twice, at once: it must write only its own results, the same bytes each
time, into arrays nobody changes in place afterwards.

Numba's own ``parallel=True`` was tried first and not kept: its pool ends every kernel at a
barrier that waits for every worker, and on a loaded machine a worker the scheduler had not
run yet held the caller for whole time slices (docs/runtime.md, Performance).

``SHOAL_WORLD_LANES=1`` (or a process allowed on one CPU only) keeps everything on the caller.
Random draws never happen inside a shared kernel, so a seed fixes every reading either way.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable

#: Pieces :func:`share` cuts a job into: enough that the two lanes end close together, few
#: enough that the per-call overhead (a numba dispatch, a lock) stays small.
PIECES = 6
#: How many of the caller's own piece times it waits for the helper's piece in hand.
PATIENCE = 1.5
#: Fewer items than this run on the caller alone (a helper's wake-up would cost more).
MIN_ITEMS = 128


class _Job:
    """One :func:`share` call: pieces taken from both ends under a lock."""

    def __init__(self, fn: Callable[[int, int], None], pieces: list[tuple[int, int]]) -> None:
        self.fn = fn
        self.pieces = pieces
        self.front, self.back = 0, len(pieces)
        self.busy: tuple[int, int] | None = None  # the piece the helper is running
        self.error: BaseException | None = None
        self.lock = threading.Condition(threading.Lock())

    def take(self, helper: bool) -> tuple[int, int] | None:
        with self.lock:
            if self.front >= self.back:
                return None
            if helper:
                self.back -= 1
                self.busy = self.pieces[self.back]
                return self.busy
            self.front += 1
            return self.pieces[self.front - 1]

    def helped(self, error: BaseException | None) -> None:
        with self.lock:
            self.busy = None
            self.error = self.error or error
            self.lock.notify_all()

    def finish(self, patience: float) -> None:
        """Wait up to ``patience`` s for the helper's piece in hand, then do it; raise errors."""
        with self.lock:
            if self.busy is not None:
                self.lock.wait(patience)
            stalled, error = self.busy, self.error
        if error is not None:
            raise error
        if stalled is not None:
            self.fn(*stalled)


class _Helper:
    """The helper thread: takes pieces of each job it is handed, from the back."""

    def __init__(self) -> None:
        self.jobs: queue.SimpleQueue[_Job] = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._run, name="shoal-world-lane", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            job = self.jobs.get()
            while (piece := job.take(helper=True)) is not None:
                try:
                    job.fn(*piece)
                except BaseException as error:  # handed to the caller, which raises it
                    job.helped(error)
                    break
                job.helped(None)


_HELPER: _Helper | None = None
_HELPER_PID = 0


def enabled() -> bool:
    """Whether :func:`share` uses the helper lane (two CPUs, not switched off)."""
    if os.environ.get("SHOAL_WORLD_LANES", "") == "1":
        return False
    return len(os.sched_getaffinity(0)) > 1


def _helper() -> _Helper:
    global _HELPER, _HELPER_PID
    if _HELPER is None or _HELPER_PID != os.getpid():  # a forked child has no such thread
        _HELPER, _HELPER_PID = _Helper(), os.getpid()
    return _HELPER


def share(fn: Callable[[int, int], None], count: int) -> None:
    """Run ``fn(a, b)`` over pieces ``[a, b)`` covering ``0..count``, on up to two threads.

    ``fn`` must release the GIL for its work (as a ``nogil`` numba kernel does) and may run its
    pieces in any order, one twice (see the module docstring). Each piece also costs a numba
    dispatch under the GIL, which the two lanes take in turns: a kernel much quicker than
    :data:`PIECES` dispatches gains nothing (the sense packing lost, so it stays on one lane).
    """
    if count < MIN_ITEMS or not enabled():
        if count:
            fn(0, count)
        return
    edges = [count * p // PIECES for p in range(PIECES + 1)]
    job = _Job(fn, [(edges[p], edges[p + 1]) for p in range(PIECES)])
    _helper().jobs.put(job)
    mine, started = 0, time.perf_counter()
    while (piece := job.take(helper=False)) is not None:
        fn(*piece)
        mine += 1
    job.finish(PATIENCE * (time.perf_counter() - started) / max(mine, 1) + 50e-6)
