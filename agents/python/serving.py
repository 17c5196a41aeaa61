"""Where a host's main thread handles senses: a queue fed by Zenoh's threads, or one channel.

``dispatch="thread"``: Zenoh's callbacks only enqueue ``(slot, payload)`` and
:func:`serve_queue` handles them on the host's thread. ``dispatch="channel"``: one FIFO channel
of ``sense/*`` and no Python callback at all (:func:`serve_channel`); a timer ends a blocking
``recv()`` every ``wait`` seconds with a session-local put on the host's wake key, so that the
host's periodic checks run. A channel host holds each act until the channel is momentarily
empty, then puts them together (:func:`put_held`).
"""

from __future__ import annotations

import queue
import threading
import traceback
from collections.abc import Callable
from typing import Any

import zenoh

from shoal.agents.slot import Slot

Handle = Callable[[Slot, bytes], None]
Fail = Callable[[str], None]


def serve_queue(senses: queue.SimpleQueue[tuple[Slot, bytes]], handle: Handle,
                stop: threading.Event, fail: Fail, wait: float) -> None:
    """Handle queued senses on this thread until none arrives within ``wait`` seconds."""
    get, get_nowait = senses.get, senses.get_nowait
    try:
        item = get(timeout=wait)
    except queue.Empty:
        return
    while not stop.is_set():
        try:
            handle(*item)
        except Exception:  # noqa: BLE001 - reported and the host stops
            fail(f"agent {item[0].id}: {traceback.format_exc()}")
            return
        try:
            item = get_nowait()
        except queue.Empty:
            try:
                item = get(timeout=wait)
            except queue.Empty:
                return


def serve_channel(session: zenoh.Session, channel: Any, by_key: dict[str, Slot],
                  wake_key: str, held: list[tuple[Any, bytes]], handle: Handle,
                  stop: threading.Event, fail: Fail, wait: float) -> None:
    """Handle senses from the ``sense/*`` channel on this thread for about ``wait`` seconds.

    ``handle`` appends each act to ``held`` (publisher, bytes); they are put whenever the
    channel is empty, and at the end.
    """
    def wake() -> None:
        try:
            session.put(wake_key, b"", allowed_destination=zenoh.Locality.SESSION_LOCAL)
        except Exception:  # noqa: BLE001, S110 - the session is closing
            pass

    timer = threading.Timer(wait, wake)
    timer.daemon = True
    timer.start()
    try:
        while not stop.is_set():
            sample = channel.try_recv()
            if sample is None:
                if held:
                    put_held(held)
                    continue
                sample = channel.recv()
            key = str(sample.key_expr)
            slot = by_key.get(key)
            if slot is None:
                if key == wake_key:
                    return
                continue  # another host's agent
            try:
                handle(slot, sample.payload.to_bytes())
            except Exception:  # noqa: BLE001 - reported and the host stops
                fail(f"agent {slot.id}: {traceback.format_exc()}")
                return
    finally:
        timer.cancel()
        put_held(held)


def put_held(held: list[tuple[Any, bytes]]) -> None:
    """Put the acts held back while more senses were queued (in the order they were made).

    A put into an idle Zenoh pipeline wakes its sending thread, which costs a put several times
    one in a burst (bench/README.md), and the world waits for all of a tick's acts anyway. No
    act waits longer than the host's next idle moment.
    """
    if not held:
        return
    for publisher, data in held:
        publisher.put(data)
    held.clear()
