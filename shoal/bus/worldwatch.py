"""Is the world still there? Its liveliness token ``world/alive``, as every other role sees it.

The world declares the token ``shoal/<sim>/world/alive`` on its session (protocol/SPEC.md §3);
the router, the analyzer and every SDK agent watch it and stop when it is gone, whoever started
them. Zenoh removes a token when its session closes, when its process dies (the socket closes:
1-3 ms) or when the link's lease expires (a hung or cut-off world: about 0.75 x the lease). Only
the world's token can end a run: a ``stop`` event on ``world/events`` is a message anyone can
put, so it only makes the watcher skip its grace period once the token is gone too.

A token that goes may come back: a process resumed after SIGSTOP finds its link closed by the
other side and reconnects about 0.2 s later, and the token reappears. So "gone" means: seen
once, absent for ``grace`` seconds (default 0.75 x :data:`shoal.bus.net.LEASE_MS`), and a fresh
liveliness query confirms it. With a SIGKILLed world every watcher stops within about
``grace`` + 0.3 s, which is inside two leases.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from shoal.bus.net import LEASE_MS, undeclare_all
from shoal.protocol import keys

GRACE = 0.75 * LEASE_MS / 1000.0
CONFIRM_TIMEOUT = 0.3


class WorldWatch:
    """Follows the world's liveliness token; :meth:`gone` says when the world has left."""

    def __init__(self, session: Any, sim: str, *, grace: float = GRACE) -> None:
        self.session = session
        self.key = keys.world_alive(sim)
        self.grace = float(grace)
        self._lock = threading.Lock()
        self.seen = False
        self.present = False
        self.absent_since: float | None = None
        self.stop_announced = False  # a stop event arrived: no grace once the token is gone
        self._confirmed_gone = False
        self._subscriber = session.liveliness().declare_subscriber(
            self.key, self._on_token, history=True)

    def _on_token(self, sample: Any) -> None:
        put = str(sample.kind).upper().endswith("PUT")
        with self._lock:
            if put:
                self.seen, self.present, self.absent_since = True, True, None
            elif self.present:
                self.present = False
                self.absent_since = time.monotonic()

    def announce_stop(self) -> None:
        """The world said it stops (``stop`` event): once its token goes, it is gone at once."""
        self.stop_announced = True

    def gone(self) -> bool:
        """True once the world's token has been seen and is gone for good (see the module)."""
        if self._confirmed_gone:
            return True
        with self._lock:
            if not self.seen or self.present or self.absent_since is None:
                return False
            waited = time.monotonic() - self.absent_since
        if waited < self.grace and not self.stop_announced:
            return False
        if self._token_listed():
            with self._lock:  # back already (the PUT may not have reached the callback yet)
                self.present, self.absent_since = True, None
            return False
        self._confirmed_gone = True
        return True

    def _token_listed(self) -> bool:
        try:
            replies = self.session.liveliness().get(self.key, timeout=CONFIRM_TIMEOUT)
            return any(reply.ok is not None for reply in replies)
        except Exception:  # noqa: BLE001 - a closing session: nothing is listed
            return False

    def close(self) -> None:
        undeclare_all([self._subscriber])


def exit_at_once(code: int) -> None:
    """End a role's process now that it has closed everything (after ``main`` returned).

    A router's interpreter shutdown measured ~1 s after its session was closed (the teardown
    of its compiled kernels), half of the two-lease budget a role has to follow a killed world
    out. Everything the role writes is closed by then, so only the standard streams and the
    logging handlers are flushed before ``os._exit``.
    """
    import logging
    import os
    import sys

    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)
