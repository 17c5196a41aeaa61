"""Ticks that only move forward, by a bounded step: how every role follows the world's clock.

Any peer can put a message on ``world/state``, ``world/clock`` or ``sense/<id>``. A reader that
believed any larger tick was stalled by one message: a ``sense/3`` of tick 2^62 made the SDK
drop every real sense as "old" (the world then waited its full lockstep timeout every tick), a
``world/state`` of tick 2^62 froze the analyzer and the router. :class:`TickFollower` accepts a
tick only when it is newer than the one it follows and at most ``step`` ahead of it.

A real jump beyond ``step`` (a reader that was stopped for a while, or that began from a forged
first message) is taken only when nothing was taken for ``settle`` wall seconds and ``confirm``
messages in a row agree on it, each within ``step`` after the one before. While the world's own
stream flows (every cycle), nothing else can move the tick; when it is the one left out, it
takes over within ``settle`` seconds. A role that knows the world was away (its liveliness
token went and came back) calls :meth:`TickFollower.forget` and takes the next tick at once.
"""

from __future__ import annotations

import time


class TickFollower:
    """The latest accepted tick of one stream (``None`` before the first)."""

    __slots__ = ("tick", "step", "confirm", "settle", "_chain", "_chain_len", "_taken_at")

    def __init__(self, step: int, *, confirm: int = 3, settle: float = 0.5,
                 start: int | None = None) -> None:
        if step < 1 or confirm < 1:
            raise ValueError("step and confirm must be >= 1")
        self.tick = start
        self.step = int(step)
        self.confirm = int(confirm)
        self.settle = float(settle)
        self._chain: int | None = None
        self._chain_len = 0
        self._taken_at = time.monotonic()

    def check(self, tick: int) -> str | None:
        """Why ``tick`` is not taken (None: it is taken and is now :attr:`tick`)."""
        current = self.tick
        if current is None or current < tick <= current + self.step:
            self._take(tick)
            return None
        chain = self._chain
        if chain is not None and chain < tick <= chain + self.step:
            self._chain_len += 1
        else:
            self._chain_len = 1
        self._chain = tick
        if (self._chain_len >= self.confirm
                and time.monotonic() - self._taken_at >= self.settle):
            self._take(tick)
            return None
        if tick <= current:
            return f"tick {tick} is not after {current}"
        return f"tick {tick} is more than {self.step} ahead of {current}"

    def forget(self) -> None:
        """Take the next tick as it is: the stream's source came back after an outage.

        Called when the world's liveliness token reappears (the role knows a jump is due);
        the bounded step still guards every tick after that one.
        """
        self.tick = None
        self._chain, self._chain_len = None, 0

    def _take(self, tick: int) -> None:
        self.tick = tick
        self._chain, self._chain_len = None, 0
        self._taken_at = time.monotonic()

    def horizon(self, ahead: int) -> int | None:
        """The largest tick a message may carry now: ``ahead`` past the one followed."""
        return None if self.tick is None else self.tick + ahead
