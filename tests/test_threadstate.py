"""keep_thread_state: a direct callback on a Zenoh thread keeps one thread state per thread.

Two real sessions over loopback (multicast off): samples from one are delivered to the other's
subscriber on Zenoh's receiving threads. A ``threading.local`` lives in the thread state, so it
survives from one callback to the next only if the thread state does.
"""

from __future__ import annotations

import socket
import threading
import time

import zenoh

from shoal.bus.threadstate import keep_thread_state


def _config(listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        c.insert_json5("listen/endpoints", f'["{listen}"]')
    if connect:
        c.insert_json5("connect/endpoints", f'["{connect}"]')
    return c


def _count_survivors(keep: bool, samples: int = 200) -> tuple[int, int]:
    """(callbacks that found the thread-local set by an earlier one, callbacks run)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    zenoh.init_log_from_env_or("error")
    receiver = zenoh.open(_config(listen=endpoint))
    sender = zenoh.open(_config(connect=endpoint))
    local = threading.local()
    seen = [0, 0]
    done = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        if keep:
            keep_thread_state()
        if getattr(local, "mark", False):
            seen[0] += 1
        local.mark = True
        seen[1] += 1
        if seen[1] == samples:
            done.set()

    try:
        sub = receiver.declare_subscriber(  # on Zenoh's own thread, as the realtime world's acts
            "t/ts", zenoh.handlers.Callback(on_sample, indirect=False))
        time.sleep(0.5)  # the route settles
        pub = sender.declare_publisher("t/ts", congestion_control=zenoh.CongestionControl.BLOCK)
        for _ in range(samples):
            pub.put(b"x")
            time.sleep(0.001)
        assert done.wait(10), f"only {seen[1]} of {samples} samples arrived"
        sub.undeclare()
    finally:
        sender.close()
        receiver.close()
    return seen[0], seen[1]


def test_without_it_each_callback_gets_a_fresh_thread_state():
    survivors, calls = _count_survivors(keep=False)
    assert calls == 200 and survivors == 0


def test_with_it_the_thread_state_outlives_the_callback():
    survivors, calls = _count_survivors(keep=True)
    # at most one first call per Zenoh receiving thread starts without the mark
    assert calls == 200 and survivors >= calls - 8
