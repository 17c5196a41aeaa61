"""What an agent host believes of what it receives besides senses' payloads, and eval values.

Every role checks what it reads (protocol/SPEC.md §6): a sense whose tick cannot be the next one
(:func:`tick_problem`), an ``rx`` or ``error`` message of a foreign id, or an ``rx`` beyond
:data:`INBOX_LIMIT` is dropped and counted through the host's ``drop``; the behaviour never
sees it. :func:`plain` turns a behaviour's ``evaluate()`` values into msgpack-ready scalars.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TextIO

import zenoh

from shoal.agents.behaviour import Rx
from shoal.agents.slot import Slot
from shoal.errors import ShoalError
from shoal.protocol import decode, keys

INBOX_LIMIT = 4096
"""Received frames an agent holds for its next sense; more are dropped (counted)."""
SENSE_AHEAD = 1
"""A sense may be at most this many ticks past the world's latest clock: the world puts
``sense/<id>`` of tick t after ``world/clock`` of t-1 on the same link, and the clock is
handled on Zenoh's receiving thread as it arrives, so it is never behind a sense that follows
it. A forged sense of the next tick, put before the real one, is therefore refused."""
REPORTED = 3
"""Dropped messages (and world rejections) whose reason is printed (the rest are counted)."""

Drop = Callable[[str, str], None]


def tick_problem(tick: int, last: int, clock: int | None) -> str | None:
    """Why a sense of ``tick`` is not believed after one of ``last``, the world at ``clock``.

    The world puts the sense of tick t after its clock of t-1, to every live agent every tick,
    so the next sense is ``last + 1`` and at most :data:`SENSE_AHEAD` past the clock. Another
    tick is believed only when the clock shows the agent fell behind (it is at ``last + 2`` or
    later: the agent was away, or its thread lags in realtime). The clock is read when the
    sense is handled, which may be later than when it arrived (Zenoh hands senses to another
    thread), so "at most one past the clock" alone would let a forged next-tick sense, put
    just before the real one, through; "the next tick only" does not.
    """
    if clock is None:
        return None
    if tick > clock + SENSE_AHEAD:
        return f"sense.tick: {tick} is ahead of the world's clock ({clock})"
    if tick != last + 1 and clock < last + 2:
        return (f"sense.tick: {tick} skips tick {last + 1} (the world's clock is at {clock}, "
                "so that one is still coming)")
    return None


def rx_callback(slot: Slot, drop: Drop) -> Callable[[zenoh.Sample], None]:
    """Queue each valid ``rx/<id>`` frame of ``slot`` for its next sense."""
    def on_rx(sample: zenoh.Sample) -> None:
        try:
            msg = decode("rx", sample.payload.to_bytes())
            if msg["id"] != slot.id:
                raise ShoalError(f"rx.id: {msg['id']} does not match the key's id {slot.id}")
            if len(slot.inbox) >= INBOX_LIMIT:  # type: ignore[arg-type]
                raise ShoalError(f"rx: {INBOX_LIMIT} frames wait for the next sense")
        except ShoalError as exc:
            drop("rx", str(exc))
            return
        slot.inbox.append(Rx.from_message(msg))  # type: ignore[union-attr]
    return on_rx


def error_callback(slot: Slot, drop: Drop, out: TextIO) -> Callable[[zenoh.Sample], None]:
    """Count the world's ``error/<id>`` replies to ``slot``; print the first few reasons."""
    def on_error(sample: zenoh.Sample) -> None:
        try:
            msg = decode("error", sample.payload.to_bytes())
            if msg["id"] != slot.id:
                raise ShoalError(f"error.id: {msg['id']} does not match the key's id "
                                 f"{slot.id}")
        except ShoalError as exc:
            drop("error", str(exc))
            return
        slot.errors += 1
        if slot.errors <= REPORTED:
            print(f"agent {slot.id}: the world rejected a message: {msg['reason']}",
                  file=out, flush=True)
    return on_error


def by_id(handlers: dict[int, Callable[[zenoh.Sample], None]]) -> Callable[[zenoh.Sample], None]:
    """A wildcard's callback: each sample to the handler of its key's agent id (else dropped)."""
    def dispatch(sample: zenoh.Sample) -> None:
        handler = handlers.get(keys.id_or_none(sample.key_expr))
        if handler is not None:
            handler(sample)
    return dispatch


def plain(value: Any) -> Any:
    """An eval value as a msgpack-ready bool, int, float or str (numpy scalars converted)."""
    item = getattr(value, "item", None)  # numpy scalars
    if item is not None:
        value = item()
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        return int(value)
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)
