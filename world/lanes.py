"""Two lanes for the world's per-agent kernels: the calling thread and one helper thread.

While the world senses, the agent hosts wait for their senses, so the machine's second core is
idle; the per-agent kernels (the sonar's nearest bodies and beams) compile with ``nogil=True``
and treat each row on its own, so a helper thread can run one on some rows while the caller
runs it on the others, with the same result bit for bit.

:func:`both` runs ``fn(0)`` on the caller and ``fn(1)`` on the helper. A kernel written for it
takes a ``progress`` pair (:func:`progress`) and its lane: lane 0 works up from the first row,
lane 1 down from the last, each publishing the rows it has finished (:func:`claim`,
:func:`finished`, atomic loads and stores), and each stops where the other has been. The caller
never waits for the helper: a helper that has not woken yet leaves every row to the caller.
Where they meet, the last row or two may be done by both, writing the same bytes: when both
finish a row at once, each may read the other's progress before the other's store lands (a
store followed by a load of another address may be reordered, even on x86) and take the other's
row too. So a kernel must write only its rows' results, into arrays the caller does not change
in place while a late helper could still write them, and draw no random numbers.

Two designs were measured first and not kept (docs/runtime.md, Performance): numba's
``parallel=True``, whose pool ends every kernel at a barrier that waits for every worker (on a
loaded machine a worker the scheduler had not run yet held the caller for whole 4 ms time
slices), and pieces of a kernel handed out one numba call at a time, where each piece's
dispatch needs the GIL and, on this VM, a thread waiting for the GIL woke up to ~1.5 ms late.
Here each lane is one numba call per kernel: the helper takes the GIL once, while the caller
runs its own lane without it.

``SHOAL_WORLD_LANES=1`` (or a process allowed on one CPU only) keeps everything on the caller.
The helpers below are inlined into kernels of other files: after changing them, clear numba's
cache (its cache sees only changes in the file of the function it compiled).
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: Fewer rows than this run on the caller alone (a helper's wake-up would cost more).
MIN_ROWS = 128


@intrinsic
def _load_acquire(typingctx, array, index):
    """``array[index]`` (int64) read with acquire ordering: never hoisted out of a loop."""
    if not (isinstance(array, types.Array) and array.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], arr, [args[1]])
        return builder.load_atomic(ptr, "acquire", 8)

    return types.int64(array, index), codegen


@intrinsic
def _store_release(typingctx, array, index, value):
    """``array[index] = value`` (int64) with release ordering: seen after the row's writes."""
    if not (isinstance(array, types.Array) and array.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], arr, [args[1]])
        number = context.cast(builder, args[2], signature.args[2], types.int64)
        builder.store_atomic(number, ptr, "release", 8)
        return context.get_dummy_value()

    return types.void(array, index, value), codegen


@numba.njit(cache=True, nogil=True, inline="always")
def first(progress, lane):
    """The row a lane starts at: 0 for lane 0, the last row for lane 1."""
    return progress[0] if lane == 0 else progress[1] - 1


@numba.njit(cache=True, nogil=True, inline="always")
def claim(progress, lane, q):
    """Whether row ``q`` is still to do (the other lane has not finished it, nor passed it)."""
    if lane == 0:
        return q < _load_acquire(progress, 1)
    return q >= _load_acquire(progress, 0) and q >= 0


@numba.njit(cache=True, nogil=True, inline="always")
def finished(progress, lane, q):
    """Publish row ``q`` as done; the next row of this lane."""
    if lane == 0:
        _store_release(progress, 0, q + 1)
        return q + 1
    _store_release(progress, 1, q)
    return q - 1


def progress(rows: int) -> np.ndarray:
    """A fresh progress pair for ``rows`` rows: lane 0 done below ``[0]``, lane 1 from ``[1]``."""
    return np.array([0, rows], dtype=np.int64)


class _Helper:
    """The helper thread: runs ``fn(1)`` for each job it is handed, ignoring errors.

    The caller's lane finishes every row the helper did not, and raises the same error there.
    """

    def __init__(self) -> None:
        self.jobs: queue.SimpleQueue[Callable[[int], None]] = queue.SimpleQueue()
        self.handed = self.returned = 0
        self.quiet = threading.Condition()
        self.thread = threading.Thread(target=self._run, name="shoal-world-lane", daemon=True)
        self.thread.start()

    def hand(self, fn: Callable[[int], None]) -> None:
        self.handed += 1
        self.jobs.put(fn)

    def _run(self) -> None:
        while True:
            fn = self.jobs.get()
            try:
                fn(1)
            except Exception:  # noqa: S110 - the caller's lane redoes the rows and raises
                pass
            with self.quiet:
                self.returned += 1
                self.quiet.notify_all()

    def settle(self) -> None:
        with self.quiet:
            while self.returned < self.handed:
                self.quiet.wait()


_HELPER: _Helper | None = None
_HELPER_PID = 0


def enabled(rows: int) -> bool:
    """Whether :func:`both` hands ``rows`` rows to two lanes (two CPUs, not switched off)."""
    if rows < MIN_ROWS or os.environ.get("SHOAL_WORLD_LANES", "") == "1":
        return False
    return len(os.sched_getaffinity(0)) > 1


def both(fn: Callable[[int], None], rows: int) -> None:
    """``fn(1)`` on the helper thread (when :func:`enabled`), then ``fn(0)`` here.

    Returns when the caller's lane has met the helper's, so every row is done; the helper may
    still be finishing a row where they met, which the caller has done as well.
    """
    start(fn, rows)()


def start(fn: Callable[[int], None], rows: int) -> Callable[[], None]:
    """:func:`both` in two halves: ``fn(1)`` to the helper now, ``fn(0)`` in the call returned.

    Work the caller does before the returned call overlaps the helper's lane, so the helper
    has a head start. What ``fn`` reads must not change before the returned call has run.
    """
    global _HELPER, _HELPER_PID
    if enabled(rows):
        if _HELPER is None or _HELPER_PID != os.getpid():  # a forked child has no such thread
            _HELPER, _HELPER_PID = _Helper(), os.getpid()
        _HELPER.hand(fn)
    return lambda: fn(0)


def settle() -> None:
    """Wait until the helper has returned from every lane handed to it (at once, almost always).

    A lane the caller has met may still be finishing its last row; a kernel that keeps
    arrays from one call to the next calls this before writing them again.
    """
    if _HELPER is not None and _HELPER_PID == os.getpid():
        _HELPER.settle()
