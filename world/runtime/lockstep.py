"""Act collection: the world's own thread drains the act channel (lockstep: until the gate is done).

The act subscriber queues samples in Zenoh (a FIFO channel) instead of handing each to a
callback thread, so no callback thread contends with the loop for the GIL (figures in
bench/README.md); a realtime world drains it once the cycle's sleep is over.
:class:`ActQueue` drains that channel: it polls for a short while (an act is
usually a fraction of a millisecond away; not after a wait of several), then blocks in
``recv()``; the
:class:`~shoal.world.runtime.clock.Waker` ends the block on a death, a stop or the deadline by a
session-local put on :func:`shoal.protocol.keys.act_wake`, which the act wildcard also matches.
"""

from __future__ import annotations

import os
import threading
import time as wallclock

import zenoh

from shoal.protocol import keys
from shoal.world.runtime.clock import LockstepGate, Waker
from shoal.world.runtime.ingress import ActInbox

WAKE_PERIOD = 0.2  # s: the longest a blocked lockstep wait goes without looking up
ACT_QUEUE = 1 << 16  # acts queued in zenoh (Rust) until the world's thread drains them
BATCH = 4096  # samples handed to the inbox at most at once
SPIN_WAIT = 1e-3
"""Wall seconds the world polls the act channel (yielding the core between polls) before it
blocks in ``recv()``: a small swarm's acts arrive within this budget, and the thread wake-up of
a blocking receive is on the cycle's critical path (figures in bench/README.md). Beyond it the
wait blocks, so a slow agent costs no more than 1 ms of polling per cycle."""
LONG_WAIT = 4 * SPIN_WAIT
"""A drain that waited longer than this for the gate: the next one blocks at once. A large swarm's
acts come in over several milliseconds, so the poll would only take the core from the hosts and
Zenoh's threads that are producing them (a 1000-agent world polled 1 ms of every cycle)."""
_yield_cpu = getattr(os, "sched_yield", lambda: wallclock.sleep(0))


class ActQueue:
    """The lockstep act subscriber (declared on ``session``) and its drain."""

    def __init__(self, session: zenoh.Session, sim: str, inbox: ActInbox, gate: LockstepGate,
                 stop_event: threading.Event) -> None:
        self.inbox, self.gate, self.stop_event = inbox, gate, stop_event
        self.wake_key = keys.act_wake(sim)
        self.subscriber = session.declare_subscriber(keys.act_wildcard(sim),
                                                     zenoh.handlers.FifoChannel(ACT_QUEUE))
        wake_key = self.wake_key
        self.waker = Waker(lambda: session.put(wake_key, b"",
                                               allowed_destination=zenoh.Locality.SESSION_LOCAL))
        self.poll = True  # poll before blocking: the last wait was short (LONG_WAIT)

    @property
    def declared(self) -> tuple[zenoh.Subscriber]:
        """What the world undeclares with its own declarations (the act subscriber)."""
        return (self.subscriber,)

    def wake(self) -> None:
        """End a blocked drain now (a death or a stop)."""
        self.waker.wake()

    def drain(self, deadline: float | None) -> None:
        """Handle queued acts; with ``deadline``, block until the gate is done or it passes.

        Everything queued is taken out first and handed to the inbox as one batch (its reader
        takes a batch in one pass); then the gate is asked, and the wait goes on if need be.
        """
        channel, inbox, gate, wake_key = self.subscriber, self.inbox, self.gate, self.wake_key
        waker, stop_event = self.waker, self.stop_event
        armed_until = -1.0
        began = wallclock.perf_counter()
        spin_until = began + SPIN_WAIT if deadline is not None and self.poll else 0.0
        samples: list[zenoh.Sample] = []
        try:
            while True:
                sample = channel.try_recv()
                if sample is None:
                    if samples:
                        inbox.receive_samples(samples, wake_key)
                        samples = []
                        if deadline is not None and gate.done():
                            self.poll = wallclock.perf_counter() - began <= LONG_WAIT
                            return
                        continue
                    now = wallclock.perf_counter()
                    if deadline is None or gate.done() or stop_event.is_set() or now >= deadline:
                        if deadline is not None:
                            self.poll = now - began <= LONG_WAIT
                        return
                    if now < spin_until:
                        # an act is usually a fraction of a millisecond away: polling (giving
                        # the core to anyone runnable between polls) saves the thread wake-up
                        # a blocking recv() costs on the cycle's critical path
                        _yield_cpu()
                        continue
                    if now >= armed_until:
                        # wake at the deadline, and at least every WAKE_PERIOD so that a
                        # signal handler (which runs only between bytecodes) is not held up
                        armed_until = min(deadline, now + WAKE_PERIOD)
                        waker.arm(armed_until)
                    sample = channel.recv()
                samples.append(sample)
                if len(samples) >= BATCH:
                    inbox.receive_samples(samples, wake_key)
                    samples = []
        finally:
            if samples:
                inbox.receive_samples(samples, wake_key)
            if armed_until > 0.0:
                waker.disarm()

    def close(self) -> None:
        """Stop the waker's watchdog (the subscriber is undeclared with the process's others)."""
        self.waker.close()
