"""Is the world still there? Its liveliness token ``world/alive``, as every other role sees it.

The world declares the token ``shoal/<sim>/world/alive`` on its session (protocol/SPEC.md §3);
the router, the analyzer and every SDK agent watch it and stop when it is gone, whoever started
them. Zenoh removes a token when its session closes, when its process dies (the socket closes:
1-3 ms) or when the link's lease expires (a hung or cut-off world: about 0.75 x the lease). Only
the world's token can end a run: a ``stop`` event on ``world/events`` is a message anyone can
put, so it only makes the watcher skip its grace period once the token is gone too.

A token that goes may come back, and how long a role waits for it depends on how it went
(protocol/SPEC.md §5.1):

- **closed**: the world was still talking (its clock or state arrived less than
  :data:`SILENCE` before the token went): its session closed or its process died, and the socket
  went with it. "Gone" means: absent for ``grace`` seconds (default 0.75 x
  :data:`shoal.bus.net.LEASE_MS`) and a fresh liveliness query confirms it. With a SIGKILLed
  world every watcher stops within about ``grace`` + 0.3 s, inside two leases.
- **lost**: the world fell silent first and its token went only when the lease expired: the
  world hangs (SIGSTOP) or the link to it is cut. Either can heal (a resumed process or a
  restored link reconnects ~0.2 s later and the token reappears), so the role waits up to
  ``window`` seconds (:data:`LOST_WINDOW`) before it believes the world gone; meanwhile
  :meth:`WorldWatch.lost` is true. When the token comes back, ``on_return`` is called (on
  Zenoh's receiving thread, before the world's next samples are handed on), so the role can
  take the world's next tick as it is instead of refusing the jump the outage made.

A role that does not report what it hears (:meth:`WorldWatch.heard`) gets the closed rule.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from shoal.bus.net import LEASE_MS, undeclare_all
from shoal.protocol import keys

GRACE = 0.75 * LEASE_MS / 1000.0
CONFIRM_TIMEOUT = 0.3
SILENCE = 0.5 * LEASE_MS / 1000.0
"""Silence before the token went that tells a hung or cut-off world from a closed one: a world
that runs puts its clock every cycle (10 ms by default), and the lease expires only after
about 0.75 x the lease of silence."""
LOST_WINDOW = 30.0
"""Seconds a role waits for a hung or cut-off world to come back before it stops."""


class WorldWatch:
    """Follows the world's liveliness token; :meth:`gone` says when the world has left."""

    def __init__(self, session: Any, sim: str, *, grace: float = GRACE,
                 window: float = LOST_WINDOW,
                 on_return: Callable[[], None] | None = None) -> None:
        self.session = session
        self.key = keys.world_alive(sim)
        self.grace = float(grace)
        self.window = float(window)
        self.on_return = on_return
        self.last_heard: float | None = None
        self.silent_before = 0.0  # seconds without the world's stream before its token went
        self.returns = 0  # times the token came back after it had gone
        self._lock = threading.Lock()
        self.seen = False
        self.present = False
        self.absent_since: float | None = None
        self.stop_announced = False  # a stop event arrived: no grace once the token is gone
        self._confirmed_gone = False
        # on the receiving thread itself (rare samples): the token's return is seen before the
        # world's next clock or sense is handed to another thread
        self._subscriber = session.liveliness().declare_subscriber(
            self.key, zenoh.handlers.Callback(self._on_token, indirect=False), history=True)

    def heard(self) -> None:
        """The world's stream (clock, state, sense) just arrived: it is running and reachable."""
        self.last_heard = time.monotonic()

    def _on_token(self, sample: Any) -> None:
        put = str(sample.kind).upper().endswith("PUT")
        returned = False
        with self._lock:
            if put:
                returned = self.seen and not self.present
                self.seen, self.present, self.absent_since = True, True, None
                if returned:
                    self.returns += 1
            elif self.present:
                self.present = False
                now = time.monotonic()
                self.absent_since = now
                heard = self.last_heard
                self.silent_before = 0.0 if heard is None else now - heard
        if returned and self.on_return is not None:
            try:
                self.on_return()
            except Exception:  # noqa: BLE001, S110 - never break Zenoh's thread
                pass

    def announce_stop(self) -> None:
        """The world said it stops (``stop`` event): once its token goes, it is gone at once."""
        self.stop_announced = True

    def farewell(self) -> str:
        """What a role prints as it stops: a stop event first means the run ended as planned."""
        return "the run is over" if self.stop_announced else "the world is gone"

    def hung_or_cut(self) -> bool:
        """The token went after the world had fallen silent (see the module)."""
        return self.silent_before >= SILENCE and not self.stop_announced

    def lost(self) -> bool:
        """The token is absent past the grace period but may still come back (hung or cut)."""
        with self._lock:
            if self._confirmed_gone or self.present or self.absent_since is None:
                return False
            waited = time.monotonic() - self.absent_since
        return waited >= self.grace and self.hung_or_cut()

    def gone(self) -> bool:
        """True once the world's token has been seen and is gone for good (see the module)."""
        if self._confirmed_gone:
            return True
        with self._lock:
            if not self.seen or self.present or self.absent_since is None:
                return False
            waited = time.monotonic() - self.absent_since
        wait = self.window if self.hung_or_cut() else self.grace
        if waited < wait and not self.stop_announced:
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


def exit_at_once(code: int, *, run_atexit: bool = False) -> None:
    """End a role's process now that it has closed everything (after ``main`` returned).

    A router's interpreter shutdown measured ~1 s after its session was closed (the teardown
    of its compiled kernels), half of the two-lease budget a role has to follow a killed world
    out. Everything the role writes is closed by then, so only the standard streams and the
    logging handlers are flushed before ``os._exit``.

    ``run_atexit`` (an agent host, whose behaviours may register exit handlers): first do what
    the interpreter's own exit does before it finalises, in its order: wait for the
    non-daemon threads, then run the ``atexit`` handlers. What is skipped is only the
    finalisation itself, and that is what aborted a host after a partition: with a link still
    being retried, Zenoh's threads outlive ``session.close()`` and may still call into Python
    (a callback, or the release of one); a finalising CPython ends such a thread with
    ``pthread_exit``, whose forced unwind crosses Rust frames that catch it, and the C runtime
    aborts the process ("FATAL: exception not rethrown", exit -6).
    """
    import atexit
    import logging
    import os
    import sys
    import threading

    if run_atexit:
        shutdown = getattr(threading, "_shutdown", None)
        if shutdown is not None:
            shutdown()  # what Py_FinalizeEx does first: join the non-daemon threads
        atexit._run_exitfuncs()
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)
