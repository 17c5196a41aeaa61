"""When a sensor kernel splits its rows over numba's threads, and into how many runs.

A lockstep world computes the readings while every agent waits for them, so the machine's other
cores are idle then: a large swarm's heaviest kernels (the sonar's beams and its nearest-body
queries) run their rows in ``numba.get_num_threads()`` runs on numba's thread pool. Each row
writes only its own agent's outputs, so the readings are the serial kernel's, bit for bit.

Below :data:`PARALLEL_MIN_ROWS` rows the pool's wake-up costs more than it saves, and the serial
kernel runs. Numba's default (``workqueue``) threading layer aborts the process if two threads
launch parallel kernels at once (the world also computes a probe reading on its ctl thread, for
``ctl set``), so one launch at a time holds :data:`_LAUNCH`; a caller that finds it taken runs
the serial kernel instead (same readings, just not split).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import numba

PARALLEL_MIN_ROWS = 256
"""Rows from which a kernel's rows are split over numba's threads (fewer: one serial run)."""
_LAUNCH = threading.Lock()


@contextmanager
def row_chunks(rows: int) -> Iterator[int]:
    """How many runs to split ``rows`` rows into: numba's thread count, or 1 (serial)."""
    threads = numba.get_num_threads()
    if rows < PARALLEL_MIN_ROWS or threads < 2 or not _LAUNCH.acquire(blocking=False):
        yield 1
        return
    try:
        yield min(threads, rows)
    finally:
        _LAUNCH.release()
