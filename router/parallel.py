"""Split a compiled pass over independent items into chunks run on a few threads at once.

Also the one background thread that evaluates a tick's new frames while the router decides
the receptions that have arrived (:meth:`shoal.router.schedule.MediumSchedule.begin_transmit`).

The router's heaviest passes — line of sight of a tick's new sender–receiver pairs and the
interference queries of a tick's decisions — treat every item on its own and are numba kernels
compiled with ``nogil``, so Python threads run their chunks truly in parallel. The answers are
those of one call over all items (nothing is summed across items), so the decisions do not
depend on the thread count. A lockstep world waits for its agents while the router works, so
the router may use every core it is given; ``SHOAL_ROUTER_THREADS`` caps it (1: no threads).

A chunked pass of the main thread uses the cores the background thread leaves: while that has
work queued (a tick's frames evaluated beside the decisions), one core fewer, since a third
thread on two cores would only take turns with the other two. The background thread's own
passes (line of sight of moving agents) keep every core: the main thread is done deciding long
before them and then waits for them.

A thread pool of the standard library suffices: the chunks are few and coarse, and numba's own
``parallel=True`` would need another threading layer and a compile per kernel signature.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

from shoal.errors import ShoalError

MIN_CHUNK = 2048
"""Fewer items than this per thread are not worth a hand-off (a few tens of microseconds)."""

_pool: ThreadPoolExecutor | None = None
_background: ThreadPoolExecutor | None = None
_BACKGROUND = "router-evaluate"  # the background thread's name
_queued = 0  # jobs submitted to the background thread and not finished
_queued_lock = threading.Lock()


def threads() -> int:
    """Threads the router's passes may use: the cores it may run on, or ``SHOAL_ROUTER_THREADS``."""
    raw = os.environ.get("SHOAL_ROUTER_THREADS", "")
    if raw:
        try:
            count = int(raw)
        except ValueError:
            raise ShoalError(f"SHOAL_ROUTER_THREADS: expected a whole number of threads, "
                             f"got {raw!r}") from None
        if count < 1:
            raise ShoalError(f"SHOAL_ROUTER_THREADS: expected at least 1 thread, got {count}")
        return count
    return max(1, min(len(os.sched_getaffinity(0)), 8))


def worth(items: int) -> bool:
    """Whether a pass over ``items`` items is worth handing to another thread."""
    return items >= MIN_CHUNK and threads() > 1


def chunked(run: Callable[[int, int], None], n: int) -> None:
    """Call ``run(lo, hi)`` over ``[0, n)`` in contiguous chunks, in parallel when worth it.

    ``run`` writes its chunk's results itself (into slices of an output array); the chunks
    are disjoint, so the result is that of ``run(0, n)``.
    """
    global _pool
    beside = _queued > 0 and not threading.current_thread().name.startswith(_BACKGROUND)
    parts = min(threads() - beside, n // MIN_CHUNK)
    if parts <= 1:
        if n:
            run(0, n)
        return
    if _pool is None or _pool._max_workers < parts:
        _pool = ThreadPoolExecutor(max_workers=parts, thread_name_prefix="router-pass")
    bounds = [n * k // parts for k in range(parts + 1)]
    futures = [_pool.submit(run, lo, hi) for lo, hi in zip(bounds[1:-1], bounds[2:], strict=True)]
    run(bounds[0], bounds[1])  # this thread takes the first chunk
    for future in futures:
        future.result()


def background(fn: Callable, *args) -> Future:
    """Run ``fn(*args)`` on the router's one background thread.

    Not on the chunk pool: a chunked pass that ``fn`` starts waits for that pool, which must
    never be waiting for it.
    """
    global _background, _queued
    if _background is None:
        _background = ThreadPoolExecutor(max_workers=1, thread_name_prefix=_BACKGROUND)
    with _queued_lock:
        _queued += 1
    future = _background.submit(fn, *args)
    future.add_done_callback(_done)
    return future


def _done(_: Future) -> None:
    global _queued
    with _queued_lock:
        _queued -= 1
