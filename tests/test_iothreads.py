"""batch_zenoh_threads: Zenoh's runtime threads get SCHED_BATCH, the caller's thread does not.

A real session over loopback (multicast off) starts Zenoh's runtime threads in this process;
the policies are read back from the kernel.
"""

from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

import pytest
import zenoh

from shoal.bus import iothreads
from shoal.bus.iothreads import batch_zenoh_threads, zenoh_threads

pytestmark = pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="Linux scheduling only")


def _linked_sessions() -> tuple[zenoh.Session, zenoh.Session]:
    """Two sessions with a link between them (Zenoh starts its tx and rx threads with a link)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    zenoh.init_log_from_env_or("error")
    sessions = []
    for key in ("listen", "connect"):
        c = zenoh.Config()
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5(f"{key}/endpoints", f'["{endpoint}"]')
        sessions.append(zenoh.open(c))
    return sessions[0], sessions[1]


def test_zenoh_threads_get_batch_and_the_caller_keeps_its_policy() -> None:
    first, second = _linked_sessions()
    try:
        before = os.sched_getscheduler(threading.get_native_id())
        names = batch_zenoh_threads()
        assert any(n.startswith("tx-") for n in names), names
        assert any(n.startswith("rx-") for n in names), names
        threads = zenoh_threads()
        assert {name for _, name in threads} == set(names)
        for tid, name in threads:
            assert os.sched_getscheduler(tid) == os.SCHED_BATCH, name
        assert threading.get_native_id() not in {tid for tid, _ in threads}
        assert os.sched_getscheduler(threading.get_native_id()) == before
        assert batch_zenoh_threads() == names  # idempotent
    finally:
        second.close()
        first.close()


def test_without_zenoh_threads_nothing_is_touched() -> None:
    # in a fresh interpreter with no session there is nothing of Zenoh's to set
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c",
         "from shoal.bus.iothreads import batch_zenoh_threads as b; print(b())"],
        capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.strip() == "[]"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="Linux /proc only")
def test_new_threads_are_batched_again_only_when_the_count_moves(monkeypatch):
    calls = []
    monkeypatch.setattr(iothreads, "batch_zenoh_threads", lambda: calls.append(1) or [])
    monkeypatch.setattr(iothreads, "_threads_seen", -1)
    iothreads.batch_new_zenoh_threads()
    iothreads.batch_new_zenoh_threads()
    assert len(calls) == 1  # nothing new: one directory listing, no walk
    release = threading.Event()
    worker = threading.Thread(target=release.wait)
    worker.start()
    try:
        iothreads.batch_new_zenoh_threads()
        assert len(calls) == 2  # a thread more: walked again
    finally:
        release.set()
        worker.join()
