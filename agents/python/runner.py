"""Run Python behaviours as agents on the bus: join, token, sense -> behaviour -> act.

One :class:`AgentHost` hosts K agents in one process over one Zenoh session; each agent keeps its
own identity on the bus (its join, its ``alive/<id>`` token, its ``sense/<id>`` subscriber and
declared ``act/<id>`` publisher), as protocol/SPEC.md §5 asks:

1. join: every agent's ``world/join`` at once, retried until answered (:mod:`.joining`);
2. per agent: declare the ``act/<id>`` publisher (reliable, BLOCK; DROP in realtime), the
   ``sense/<id>`` subscriber (and ``error/<id>``; ``rx/<id>``, ``tx/<id>``, ``eval/<id>`` only
   when the behaviour uses them), *then* the liveliness token, so no sense after the token is
   missed. A ``channel`` host subscribes ``sense/*``, ``error/*`` and ``rx/*`` once each and
   hands every sample to the agent its key names (:mod:`.serving`);
3. every ``sense/<id>`` runs, on Zenoh's receiving thread (``dispatch="inline"``, the default;
   different agents' behaviours may overlap, their puts releasing the GIL, and a per-agent lock
   keeps each behaviour to one call at a time) or on the host's main thread
   (``dispatch="thread"`` or ``"channel"``): decode and validate (protocol/SPEC.md §4.3 and §6),
   check the tick, ``behaviour.act``, pack, put (with the sense's tick);
4. stop on SIGINT/SIGTERM, when the world's liveliness token ``world/alive`` is gone
   (:class:`shoal.bus.worldwatch.WorldWatch`: the world stopped or was killed; a world that
   hangs or is cut off is waited for, and its slots taken back when it returns:
   :mod:`.rejoin`), or when the launcher that started the process (``SHOAL_LAUNCHER_PID``) is
   gone. Tokens are undeclared first, so the world marks the agents dead at once.

Every role checks what it reads (:mod:`.inbound`): a bad message is dropped and counted
(:attr:`AgentHost.dropped`), the first few reasons printed, the counts printed at exit; it never
reaches the behaviour. A ``stop`` event on ``world/events`` does not stop the host: anyone can
put one; only the world's token going does. A behaviour that raises stops the host with the
traceback (exit status 1): a broken behaviour is a bug to see, not a silent no-op.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time as wallclock
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import msgpack
import zenoh

from shoal.agents import joining, serving
from shoal.agents.behaviour import AgentInfo, Behaviour, Reading
from shoal.agents.inbound import (
    REPORTED,
    by_id,
    error_callback,
    plain,
    rx_callback,
    tick_problem,
)
from shoal.agents.rejoin import Rejoin
from shoal.agents.slot import AgentError, AgentSpec, Slot
from shoal.bus.iothreads import batch_zenoh_threads
from shoal.bus.net import undeclare_all
from shoal.bus.routes import declare_keys
from shoal.bus.worldwatch import WorldWatch
from shoal.errors import ShoalError
from shoal.heap import freeze_startup_heap
from shoal.protocol import decode, decode_sense, encode, keys
from shoal.protocol.ticks import TickFollower

_packb = msgpack.packb

DISPATCH = ("auto", "inline", "thread", "channel")
"""Where senses are handled: on Zenoh's receiving thread (``inline``: no hand-off, the fastest
for a few agents), on the host's main thread fed by a queue (``thread``), or on the main thread
draining one Zenoh FIFO channel of ``sense/*`` (``channel``: no Python callback at all, so
Zenoh's threads never contend for the GIL; the host filters out senses of agents it does not
host). ``auto`` is ``channel`` from
:data:`CHANNEL_FROM` agents on, and also for a host of several agents that hosts at least half
of the world's agents (``world/ctl`` status, asked once after the join: then the other hosts'
senses it filters out are no more than its own); ``inline`` otherwise. The cycle rates behind
these choices are in bench/README.md."""
CHANNEL_FROM = 32
SENSE_QUEUE = 1 << 16
IDLE_CHECK = 2.0
"""Wall seconds without any sense after which a host that never saw the world's token asks
``world/ctl`` whether it is gone."""
CLOCK_STEP = 8
"""The largest jump of ``world/clock`` taken from one message (a longer one takes three in a
row, :class:`~shoal.protocol.ticks.TickFollower`)."""


class AgentHost:
    """K agents in one process: ``join()``, then ``run()`` until stopped, then ``close()``."""

    def __init__(self, session: zenoh.Session, sim: str, specs: Sequence[AgentSpec], *,
                 join_timeout: float = 30.0, eval_interval: float = 0.1,
                 dispatch: str = "inline", out: Any = None) -> None:
        if not specs:
            raise AgentError("no agents to host")
        self.session = session
        self.sim = sim
        keys.prefix(sim)  # checks the name
        self.specs = list(specs)
        self.join_timeout = float(join_timeout)
        self.eval_interval = float(eval_interval)
        if dispatch not in DISPATCH:
            raise AgentError(f"dispatch: expected one of {', '.join(DISPATCH)}, got {dispatch!r}")
        self._auto = dispatch == "auto"
        if dispatch == "auto":
            dispatch = "channel" if len(specs) >= CHANNEL_FROM else "inline"
        self.dispatch = dispatch
        self._senses: Any = None
        self._wake_key = keys.sense_wake(sim)
        self._slot_by_key: dict[str, Slot] = {}
        self._slot_by_id: dict[int, Slot] = {}
        self._held: list[tuple[Any, bytes]] | None = None  # channel: acts not yet put
        self._queue: queue.SimpleQueue[tuple[Slot, bytes]] = queue.SimpleQueue()
        launcher = os.environ.get("SHOAL_LAUNCHER_PID", "")
        self._launcher = int(launcher) if launcher.isdigit() else None
        self.out = out if out is not None else sys.stderr
        self.slots: list[Slot] = []
        self.stop_event = threading.Event()
        self.failure: str | None = None
        self.senses = 0
        self._last_sense = wallclock.monotonic()
        self._host_entities: list[Any] = []
        self._tokens: list[zenoh.LivelinessToken] = []
        self.clock: TickFollower | None = None  # the world's tick, from world/clock
        self.watch: WorldWatch | None = None
        self.rejoin = Rejoin(self)
        self.dropped: dict[str, int] = {}  # stream -> bad messages dropped
        self._drop_lock = threading.Lock()

    # -- joining -----------------------------------------------------------------------------
    def join(self) -> list[AgentInfo]:
        """Join every agent (all queries in flight at once); AgentError naming the refusal.

        Returns an empty list when asked to stop before every agent has joined.
        """
        replies = joining.join_all(self.session, self.sim, self.specs,
                                   timeout=self.join_timeout, stop_event=self.stop_event,
                                   orphaned=self.orphaned, drop=self.drop)
        if replies is None:
            return []
        self.clock = TickFollower(CLOCK_STEP, start=max(r["tick"] for r in replies))
        infos = []
        for reply, spec in zip(replies, self.specs, strict=True):
            info = AgentInfo.from_reply(reply, spec.params)
            behaviour = spec.behaviour()
            behaviour.bind(info)
            self.slots.append(Slot(info, behaviour))
            infos.append(info)
        if self._auto and self.dispatch == "inline" and len(self.slots) > 1:
            agents = (joining.world_status(self.session, self.sim) or {}).get("agents")
            if type(agents) is int and 2 * len(self.slots) >= agents:
                self.dispatch = "channel"
        self._declare()
        return infos

    def drop(self, stream: str, reason: str) -> None:
        """Count one bad inbound message; print the first few reasons."""
        with self._drop_lock:
            count = self.dropped[stream] = self.dropped.get(stream, 0) + 1
            total = sum(self.dropped.values())
        if total <= REPORTED:
            print(f"agents {self.id_text()}: dropped a bad {stream} message ({count} so far): "
                  f"{reason[:300]}", file=self.out, flush=True)

    def _declare(self) -> None:
        s = self.session
        for slot in self.slots:
            slot.declare_publishers(s, self.sim, self.eval_interval)
            if self.dispatch == "channel":
                self._slot_by_key[keys.sense(self.sim, slot.id)] = slot
                self._slot_by_id[slot.id] = slot
                continue
            if slot.inbox is not None:
                slot.entities.append(s.declare_subscriber(
                    keys.rx(self.sim, slot.id), rx_callback(slot, self.drop)))
            slot.entities.append(s.declare_subscriber(
                keys.error(self.sim, slot.id), error_callback(slot, self.drop, self.out)))
            slot.entities.append(s.declare_subscriber(
                keys.sense(self.sim, slot.id), self._sense_callback(slot)))
        if self.dispatch == "channel":
            self._declare_wildcards()
        # the clock runs on Zenoh's receiving thread (not a callback thread of its own), so it
        # is up to date before the next sense is even handed on
        self._host_entities.append(s.declare_subscriber(
            keys.clock(self.sim), zenoh.handlers.Callback(self._on_clock, indirect=False)))
        self._host_entities.append(s.declare_subscriber(keys.events(self.sim), self._on_events))
        self.watch = WorldWatch(s, self.sim, on_return=self.rejoin.world_back)
        self._last_sense = wallclock.monotonic()
        liveliness = s.liveliness()
        self._tokens = [liveliness.declare_token(keys.alive(self.sim, slot.id))
                        for slot in self.slots]

    def _declare_wildcards(self) -> None:
        """One ``sense/*`` channel, one ``error/*`` (``rx/*``) subscriber, the agents' keys."""
        # each subscription costs every sample a match (samples of agents not held here are
        # dropped by key); declared keys let Zenoh cache their routes (bus.routes.declare_keys)
        s, sim = self.session, self.sim
        self._senses = s.declare_subscriber(keys.sense_wildcard(sim),
                                            zenoh.handlers.FifoChannel(SENSE_QUEUE))
        self._host_entities.append(self._senses)
        slots = self._slot_by_id.items()
        self._host_entities.append(s.declare_subscriber(keys.error_wildcard(sim), by_id(
            {i: error_callback(slot, self.drop, self.out) for i, slot in slots})))
        if any(slot.inbox is not None for slot in self.slots):
            self._host_entities.append(s.declare_subscriber(keys.rx_wildcard(sim), by_id(
                {i: rx_callback(slot, self.drop) for i, slot in slots
                 if slot.inbox is not None})))
        self._host_entities.append(declare_keys(s, [key for slot in self.slots
                                                    for key in slot.inbound_keys(sim)]))

    # -- hot path (Zenoh threads) -----------------------------------------------------------
    def _sense_callback(self, slot: Slot) -> Callable[[zenoh.Sample], None]:
        if self.dispatch == "thread":
            put = self._queue.put

            def enqueue(sample: zenoh.Sample) -> None:
                put((slot, sample.payload.to_bytes()))
            return enqueue

        lock = slot.lock

        def on_sense(sample: zenoh.Sample) -> None:
            if self.stop_event.is_set():
                return
            try:
                data = sample.payload.to_bytes()
                with lock:
                    self.handle_sense(slot, data)
            except Exception:  # noqa: BLE001 - reported and the host stops
                self.fail(f"agent {slot.id}: {traceback.format_exc()}")
        return on_sense

    def handle_sense(self, slot: Slot, data: bytes) -> None:
        """Check one sense, run the behaviour, put its act (the whole per-tick path).

        A malformed sense, or one whose tick is beyond the world's clock, is dropped and
        counted; the behaviour never sees it.
        """
        try:
            msg = decode_sense(data, slot.id)
        except ShoalError as exc:
            self.drop("sense", str(exc))
            return
        tick = msg["tick"]
        last = slot.last_tick
        if tick <= last:
            return  # a duplicate (e.g. also answered by a query): already acted on
        problem = tick_problem(tick, last, self.clock.tick if self.clock is not None else None)
        if problem is not None:
            self.drop("sense", problem)
            return
        slot.last_tick = tick
        self.senses += 1
        self._last_sense = wallclock.monotonic()
        behaviour = slot.behaviour
        inbox = slot.inbox
        if inbox:
            while inbox:
                behaviour.on_message(inbox.popleft())
        reading = Reading(slot.id, tick, msg["time"], msg["sensors"])
        action = behaviour.act(reading)
        data = _packb(action.message(slot.id, tick))
        if self._held is None:
            slot.act_pub.put(data)  # type: ignore[union-attr]
        else:
            self._held.append((slot.act_pub, data))
        if slot.tx_pub is not None:
            self._send_messages(slot, behaviour, tick)
        if slot.eval_pub is not None and reading.time >= slot.next_eval:
            slot.next_eval = reading.time + slot.eval_every
            self._send_eval(slot, tick, behaviour)

    def _send_messages(self, slot: Slot, behaviour: Behaviour, tick: int) -> None:
        for tx in behaviour.messages() or ():
            slot.frame += 1
            slot.tx_pub.put(encode("tx", {  # type: ignore[union-attr]
                "v": 1, "id": slot.id, "frame": slot.frame, "medium": tx.medium,
                "dst": int(tx.dst), "data": bytes(tx.data), "tick": tick}))

    def _send_eval(self, slot: Slot, tick: int, behaviour: Behaviour) -> None:
        values = behaviour.evaluate()
        if not values:
            return
        params = {str(k): plain(v) for k, v in values.items()}
        slot.eval_pub.put(encode("eval", {  # type: ignore[union-attr]
            "v": 1, "id": slot.id, "tick": tick, "params": params}))

    def _on_clock(self, sample: zenoh.Sample) -> None:
        watch = self.watch
        if watch is not None:
            watch.heard()
        try:
            tick = decode("clock", sample.payload.to_bytes())["tick"]
        except ShoalError as exc:
            self.drop("clock", str(exc))
            return
        clock = self.clock
        if clock is not None and tick != clock.tick:
            problem = clock.check(tick)
            if problem is not None:
                self.drop("clock", f"clock.tick: {problem}")

    def _on_events(self, sample: zenoh.Sample) -> None:
        """A ``stop`` event only shortens the wait once the world's token is gone."""
        data = sample.payload.to_bytes()
        if b"stop" not in data or self.watch is None:
            return
        try:
            events = decode("events", data)["events"]
        except ShoalError:
            return
        if any(event.get("type") == "stop" for event in events):
            self.watch.announce_stop()

    # -- control -----------------------------------------------------------------------------
    def fail(self, reason: str) -> None:
        """Record the first failure and stop."""
        if self.failure is None:
            self.failure = reason
        self.stop_event.set()

    def request_stop(self) -> None:
        self.stop_event.set()

    def _serve_channel(self, wait: float) -> None:
        """Handle senses from the ``sense/*`` channel for about ``wait`` seconds, acts held."""
        held: list[tuple[Any, bytes]] = []
        self._held = held
        try:
            serving.serve_channel(self.session, self._senses, self._slot_by_key, self._wake_key,
                                  held, self.handle_sense, self.stop_event, self.fail, wait)
        finally:
            self._held = None

    def orphaned(self) -> bool:
        """True when started by a launcher (``SHOAL_LAUNCHER_PID``) that is no longer our parent."""
        return self._launcher is not None and os.getppid() != self._launcher

    def run(self) -> int:
        """Serve senses until stopped; 0 after a clean stop, 1 after a failure."""
        threaded = self.dispatch == "thread"
        freeze_startup_heap()  # the behaviours are built: keep the collector off the loop
        batch_zenoh_threads()  # Zenoh's I/O threads stop preempting this one (shoal.bus.iothreads)
        while not self.stop_event.is_set():
            if self.orphaned():
                print(f"agents {self.id_text()}: the launcher is gone; stopping",
                      file=self.out, flush=True)
                break
            if threaded:
                serving.serve_queue(self._queue, self.handle_sense, self.stop_event, self.fail,
                                    0.25)
            elif self.dispatch == "channel":
                self._serve_channel(0.25)
            elif self.stop_event.wait(0.25):
                break
            if self.stop_event.is_set():
                break
            if self._world_left():
                said = self.watch.farewell() if self.watch is not None else "the world is gone"
                print(f"agents {self.id_text()}: {said}; stopping", file=self.out, flush=True)
                break
            self.rejoin.check()
        if self.dropped:
            counts = ", ".join(f"{k} {v}" for k, v in sorted(self.dropped.items()))
            print(f"agents {self.id_text()}: dropped {sum(self.dropped.values())} bad messages "
                  f"({counts})", file=self.out, flush=True)
        if self.failure:
            print(self.failure, file=self.out, flush=True)
            return 1
        return 0

    def _world_left(self) -> bool:
        """The world's token is gone (or, never having seen it, ``world/ctl`` says so)."""
        watch = self.watch
        if watch is not None and watch.seen:
            return watch.gone()
        if wallclock.monotonic() - self._last_sense > IDLE_CHECK:
            self._last_sense = wallclock.monotonic()
            return joining.world_stopped(self.session, self.sim)
        return False

    def note(self, text: str) -> None:
        print(f"agents {self.id_text()}: {text}", file=self.out, flush=True)

    def id_text(self) -> str:
        ids = [slot.id for slot in self.slots] or [s.id for s in self.specs if s.id is not None]
        if len(ids) > 3 and ids == list(range(ids[0], ids[-1] + 1)):
            return f"{ids[0]}..{ids[-1]}"
        return ",".join(str(i) for i in ids)

    def close(self) -> None:
        """Undeclare the tokens (the world marks the agents dead), then everything else."""
        self.stop_event.set()
        undeclare_all(self._tokens)
        self._tokens = []
        undeclare_all(self._host_entities)
        if self.watch is not None:
            self.watch.close()
        for slot in self.slots:
            slot.close()
