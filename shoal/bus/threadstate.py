"""Keep a Python thread state on the Zenoh threads that run our direct callbacks.

A callback declared with ``zenoh.handlers.Callback(f, indirect=False)`` runs on Zenoh's own
(Rust) receiving thread, with no hop to a Python thread (the realtime world takes its acts so).
Such a thread has no Python thread state of its own, so every call creates one and destroys it
afterwards, and with it the 16 KiB frame stack CPython maps for each thread state: an
``mmap``, fresh pages faulted in, an ``munmap``, per sample (strace shows ``gettid,
mmap(16384), munmap`` on Zenoh's ``rx`` threads; the page-fault rates are in bench/README.md).
:func:`keep_thread_state`, called at the top of such a callback, takes one extra
``PyGILState_Ensure`` the first time it runs on a thread, so that thread's state outlives the
call and is reused by every later one (one thread state per Zenoh thread, for the process's
life). Callbacks with the default ``indirect=True`` run on a Python thread and need none of it.
"""

from __future__ import annotations

import ctypes
import threading

_local = threading.local()
_ensure = ctypes.pythonapi.PyGILState_Ensure


def keep_thread_state() -> None:
    """Make the calling thread's Python thread state permanent (cheap after the first call)."""
    if not getattr(_local, "kept", False):
        _ensure()
        _local.kept = True
