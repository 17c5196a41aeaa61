"""Run Python behaviours as agents on the bus: join, token, sense -> behaviour -> act.

One :class:`AgentHost` hosts K agents in one process over one Zenoh session; each agent keeps its
own identity on the bus (its join, its ``alive/<id>`` token, its ``sense/<id>`` subscriber and
declared ``act/<id>`` publisher), as protocol/SPEC.md §5 asks:

1. join: ``get world/join {v, kind, id?}`` for every agent at once, retried every 0.2 s until a
   reply arrives (a get with no queryable returns at once) or ``join_timeout`` passes;
2. per agent: declare the ``act/<id>`` publisher (reliable, BLOCK; DROP in realtime), the
   ``sense/<id>`` subscriber (and ``error/<id>``; ``rx/<id>``, ``tx/<id>``, ``eval/<id>`` only
   when the behaviour uses them), *then* the liveliness token, so no sense after the token is
   missed. A ``channel`` host (below) subscribes ``sense/*``, ``error/*`` and ``rx/*`` once
   each and hands every sample to the agent its key names;
3. every ``sense/<id>`` runs, on Zenoh's receiving thread (``dispatch="inline"``, the default)
   (Zenoh delivers on several threads, so different agents' behaviours may overlap — their puts
   release the GIL, which pipelines the host, where one host-wide lock was slower (figures in
   bench/README.md); a per-agent lock keeps each behaviour to one call at a time)
   or on the host's main thread fed by a queue (``dispatch="thread"``): decode and validate
   (protocol/SPEC.md §4.3 and §6: schema, limits, finite floats, the key's id), check the tick,
   ``behaviour.act``, pack, put (with the sense's tick);
4. stop on SIGINT/SIGTERM, when the world's liveliness token ``world/alive`` is gone
   (:class:`shoal.bus.worldwatch.WorldWatch`: the world stopped, was killed or hung past its
   lease), or when the launcher that started the process (``SHOAL_LAUNCHER_PID``) is gone.
   Tokens are undeclared first, so the world marks the agents dead at once.

Every role checks what it reads (protocol/SPEC.md §6): a sense, rx, error, clock or join reply
that is malformed, of a foreign id, or whose tick is not after the agent's last one and at most
:data:`SENSE_AHEAD` past the world's clock (``world/clock``, itself followed by a
:class:`~shoal.protocol.ticks.TickFollower`) is dropped and counted (:attr:`AgentHost.dropped`),
the first few reasons printed, the counts printed at exit; it never reaches the behaviour. A
``stop`` event on ``world/events`` does not stop the host: anyone can put one; only the world's
token going does.

A behaviour that raises stops the host with the traceback (exit status 1): a broken behaviour is
a bug to see, not a silent no-op.
"""

from __future__ import annotations

import logging
import os
import queue
import sys
import threading
import time as wallclock
import traceback
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import msgpack
import zenoh

from shoal.agents.behaviour import AgentInfo, Behaviour, Reading, Rx, overrides
from shoal.bus.iothreads import batch_zenoh_threads
from shoal.bus.worldwatch import WorldWatch
from shoal.errors import ShoalError
from shoal.heap import freeze_startup_heap
from shoal.protocol import decode, decode_sense, encode, keys
from shoal.protocol.qos import ENCODING, per_tick_publisher_options
from shoal.protocol.ticks import TickFollower

log = logging.getLogger("shoal.agents")

_packb = msgpack.packb

DISPATCH = ("auto", "inline", "thread", "channel")
"""Where senses are handled: on Zenoh's receiving thread (``inline``: no hand-off, the fastest
for a few agents), on the host's main thread fed by a queue
(``thread``), or on the main thread draining one Zenoh FIFO channel of ``sense/*``
(``channel``: no Python callback at all, so Zenoh's threads never contend for the GIL; the
host filters out senses of agents it does not host). ``auto`` is ``channel`` from
:data:`CHANNEL_FROM` agents on, and also for a host of several agents that hosts at least half
of the world's agents (``world/ctl`` status, asked once after the join: then the other hosts'
senses it filters out are no more than its own); ``inline`` otherwise. The cycle rates behind
these choices are in bench/README.md."""
CHANNEL_FROM = 32
SENSE_QUEUE = 1 << 16
INBOX_LIMIT = 4096
"""Received frames an agent holds for its next sense; more are dropped (counted)."""
JOIN_RETRY = 0.2
IDLE_CHECK = 2.0
"""Wall seconds without any sense after which a host that never saw the world's token asks
``world/ctl`` whether it is gone."""
SENSE_AHEAD = 1
"""A sense may be at most this many ticks past the world's latest clock: the world puts
``sense/<id>`` of tick t after ``world/clock`` of t-1 on the same link, and the clock is
handled on Zenoh's receiving thread as it arrives, so it is never behind a sense that follows
it. A forged sense of the next tick, put before the real one, is therefore refused."""
CLOCK_STEP = 8
"""The largest jump of ``world/clock`` taken from one message (a longer one takes three in a
row, :class:`~shoal.protocol.ticks.TickFollower`)."""
REPORTED = 3
"""Dropped messages whose reason is printed (the rest are counted)."""


class AgentError(ShoalError):
    """An agent could not join or run; the message says which agent and why."""


@dataclass
class AgentSpec:
    """One agent to host: its kind, the slot asked for (None: first free) and its behaviour."""

    kind: str
    behaviour: Callable[[], Behaviour]
    id: int | None = None
    params: Mapping[str, Any] = field(default_factory=dict)


class _Slot:
    """One hosted agent's identity, behaviour and declared entities (hot-path state)."""

    __slots__ = ("id", "info", "behaviour", "act_pub", "tx_pub", "eval_pub", "entities",
                 "last_tick", "inbox", "frame", "next_eval", "eval_every", "errors", "lock")

    def __init__(self, info: AgentInfo, behaviour: Behaviour) -> None:
        self.id = info.id
        self.info = info
        self.behaviour = behaviour
        self.act_pub: zenoh.Publisher | None = None
        self.tx_pub: zenoh.Publisher | None = None
        self.eval_pub: zenoh.Publisher | None = None
        self.entities: list[Any] = []
        self.last_tick = -1
        self.inbox: deque[Rx] | None = None
        self.frame = 0
        self.next_eval = 0.0
        self.eval_every = 0.0
        self.errors = 0
        self.lock = threading.Lock()  # one call of this agent's behaviour at a time


class AgentHost:
    """K agents in one process: ``join()``, then ``run()`` until stopped, then ``close()``."""

    def __init__(self, session: zenoh.Session, sim: str, specs: Sequence[AgentSpec], *,
                 join_timeout: float = 30.0, eval_interval: float = 0.1,
                 dispatch: str = "inline", out: Any = None) -> None:
        if not specs:
            raise AgentError("no agents to host")
        self.session = session
        self.sim = sim
        self.prefix = keys.prefix(sim)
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
        self._slot_by_key: dict[str, _Slot] = {}
        self._slot_by_id: dict[int, _Slot] = {}
        self._held: list[tuple[Any, bytes]] | None = None  # channel: acts not yet put
        self._queue: queue.SimpleQueue[tuple[_Slot, bytes]] = queue.SimpleQueue()
        launcher = os.environ.get("SHOAL_LAUNCHER_PID", "")
        self._launcher = int(launcher) if launcher.isdigit() else None
        self.out = out if out is not None else sys.stderr
        self.slots: list[_Slot] = []
        self.stop_event = threading.Event()
        self.failure: str | None = None
        self.senses = 0
        self._last_sense = wallclock.monotonic()
        self._host_entities: list[Any] = []
        self._tokens: list[zenoh.LivelinessToken] = []
        self.clock: TickFollower | None = None  # the world's tick, from world/clock
        self.watch: WorldWatch | None = None
        self.dropped: dict[str, int] = {}  # stream -> bad messages dropped
        self._drop_lock = threading.Lock()

    # -- joining -----------------------------------------------------------------------------
    def join(self) -> list[AgentInfo]:
        """Join every agent (all queries in flight at once); AgentError naming the refusal.

        Returns an empty list when asked to stop before every agent has joined.
        """
        key = keys.join(self.sim)
        pending = dict(enumerate(self.specs))
        replies: dict[int, dict[str, Any]] = {}
        deadline = wallclock.monotonic() + self.join_timeout
        while pending:
            handlers = {}
            for index, spec in pending.items():
                request: dict[str, Any] = {"v": 1, "kind": spec.kind, "lang": "python"}
                if spec.id is not None:
                    request["id"] = spec.id
                handlers[index] = self.session.get(
                    key, payload=encode("join_request", request), timeout=2.0)
            for index, handler in handlers.items():
                for reply in handler:
                    if reply.ok is None:
                        continue
                    data = self._join_reply(self.specs[index], reply.ok.payload.to_bytes())
                    if data is None:
                        continue
                    if not data["ok"]:
                        spec = self.specs[index]
                        who = f"agent {spec.id}" if spec.id is not None else "an agent"
                        raise AgentError(f"{who} of kind {spec.kind!r}: the world refused the "
                                         f"join: {data.get('error', 'no reason given')}")
                    replies[index] = data
                    break
            pending = {i: s for i, s in pending.items() if i not in replies}
            if not pending:
                break
            if self.stop_event.is_set() or self.orphaned():
                return []
            if wallclock.monotonic() >= deadline:
                raise AgentError(f"no world answered on {key} within {self.join_timeout:g} s "
                                 f"({len(pending)} of {len(self.specs)} agents not joined); "
                                 "is `shoal world` running with the same --sim and endpoints?")
            self.stop_event.wait(JOIN_RETRY)
        self.clock = TickFollower(CLOCK_STEP, start=max(r["tick"] for r in replies.values()))
        infos = []
        for index, spec in enumerate(self.specs):
            info = AgentInfo.from_reply(replies[index], spec.params)
            behaviour = spec.behaviour()
            behaviour.bind(info)
            self.slots.append(_Slot(info, behaviour))
            infos.append(info)
        if self._auto and self.dispatch == "inline" and len(self.slots) > 1:
            world_agents = self._world_agents()
            if world_agents is not None and 2 * len(self.slots) >= world_agents:
                self.dispatch = "channel"
        self._declare()
        return infos

    def _join_reply(self, spec: AgentSpec, data: bytes) -> dict[str, Any] | None:
        """A validated join reply for ``spec`` (None: dropped and counted)."""
        try:
            reply = decode("join_reply", data)
            if reply["ok"]:
                if spec.id is not None and reply["id"] != spec.id:
                    raise AgentError(f"join_reply.id: {reply['id']} is not the slot asked for, "
                                     f"{spec.id}")
                if reply["kind"] != spec.kind:
                    raise AgentError(f"join_reply.kind: {reply['kind']!r:.70} is not the kind "
                                     f"asked for, {spec.kind!r}")
                if reply["sim"] != self.sim:
                    raise AgentError(f"join_reply.sim: {reply['sim']!r:.70} is not {self.sim!r}")
            return reply
        except ShoalError as exc:
            self.drop("join_reply", str(exc))
            return None

    def drop(self, stream: str, reason: str) -> None:
        """Count one bad inbound message; print the first few reasons."""
        with self._drop_lock:
            count = self.dropped[stream] = self.dropped.get(stream, 0) + 1
            total = sum(self.dropped.values())
        if total <= REPORTED:
            print(f"agents {self.id_text()}: dropped a bad {stream} message ({count} so far): "
                  f"{reason[:300]}", file=self.out, flush=True)

    def _world_agents(self) -> int | None:
        """The world's number of agent slots from ``world/ctl`` status (None: no answer)."""
        payload = encode("ctl_request", {"v": 1, "cmd": "status"})
        try:
            for reply in self.session.get(keys.ctl(self.sim), payload=payload, timeout=1.0):
                if reply.ok is None:
                    continue
                status = decode("ctl_reply", reply.ok.payload.to_bytes()).get("status") or {}
                agents = status.get("agents")
                return agents if type(agents) is int else None
        except ShoalError:
            return None
        return None

    def _declare(self) -> None:
        s = self.session
        for slot in self.slots:
            realtime = slot.info.mode == "realtime"
            slot.act_pub = s.declare_publisher(keys.act(self.sim, slot.id),
                                               **per_tick_publisher_options(realtime=realtime))
            slot.entities.append(slot.act_pub)
            b = slot.behaviour
            if overrides(b, "messages"):
                slot.tx_pub = s.declare_publisher(
                    keys.tx(self.sim, slot.id), encoding=ENCODING,
                    congestion_control=zenoh.CongestionControl.BLOCK)
                slot.entities.append(slot.tx_pub)
            if overrides(b, "evaluate") and self.eval_interval > 0:
                slot.eval_pub = s.declare_publisher(
                    keys.eval_(self.sim, slot.id), encoding=ENCODING,
                    congestion_control=zenoh.CongestionControl.BLOCK)
                slot.eval_every = self.eval_interval
                slot.entities.append(slot.eval_pub)
            if overrides(b, "on_message"):
                slot.inbox = deque()
            if self.dispatch == "channel":
                self._slot_by_key[keys.sense(self.sim, slot.id)] = slot
                self._slot_by_id[slot.id] = slot
                continue
            if slot.inbox is not None:
                slot.entities.append(s.declare_subscriber(
                    keys.rx(self.sim, slot.id), self._rx_callback(slot)))
            slot.entities.append(s.declare_subscriber(
                keys.error(self.sim, slot.id), self._error_callback(slot)))
            slot.entities.append(s.declare_subscriber(
                keys.sense(self.sim, slot.id), self._sense_callback(slot)))
        if self.dispatch == "channel":
            self._declare_wildcards()
        # the clock runs on Zenoh's receiving thread (not a callback thread of its own), so it
        # is up to date before the next sense is even handed on
        self._host_entities.append(s.declare_subscriber(
            keys.clock(self.sim), zenoh.handlers.Callback(self._on_clock, indirect=False)))
        self._host_entities.append(s.declare_subscriber(keys.events(self.sim), self._on_events))
        self.watch = WorldWatch(s, self.sim)
        self._last_sense = wallclock.monotonic()
        liveliness = s.liveliness()
        self._tokens = [liveliness.declare_token(keys.alive(self.sim, slot.id))
                        for slot in self.slots]

    def _declare_wildcards(self) -> None:
        """One ``sense/*`` channel and one ``error/*`` (and ``rx/*``) subscriber for the host.

        Every declared subscription costs each incoming sample a match, so a thousand
        ``error/<id>`` subscribers in one session cut a bare ping-pong's rate by four (figures
        in bench/README.md). Samples of agents this host does not hold are dropped by key.
        """
        s, sim = self.session, self.sim
        self._senses = s.declare_subscriber(keys.sense_wildcard(sim),
                                            zenoh.handlers.FifoChannel(SENSE_QUEUE))
        self._host_entities.append(self._senses)
        self._host_entities.append(s.declare_subscriber(
            keys.error_wildcard(sim), self._by_id(self._error_callback)))
        if any(slot.inbox is not None for slot in self.slots):
            self._host_entities.append(s.declare_subscriber(
                keys.rx_wildcard(sim), self._by_id(self._rx_callback, rx_only=True)))

    def _by_id(self, make: Callable[[_Slot], Callable[[zenoh.Sample], None]],
               rx_only: bool = False) -> Callable[[zenoh.Sample], None]:
        """A wildcard callback that hands each sample to ``make(slot)`` of its key's agent."""
        handlers = {ident: make(slot) for ident, slot in self._slot_by_id.items()
                    if not rx_only or slot.inbox is not None}

        def dispatch(sample: zenoh.Sample) -> None:
            handler = handlers.get(keys.id_or_none(sample.key_expr))
            if handler is not None:
                handler(sample)
        return dispatch

    # -- hot path (Zenoh threads) -----------------------------------------------------------
    def _sense_callback(self, slot: _Slot) -> Callable[[zenoh.Sample], None]:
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

    def handle_sense(self, slot: _Slot, data: bytes) -> None:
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
        problem = _tick_problem(tick, last, self.clock.tick if self.clock is not None else None)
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

    def _send_messages(self, slot: _Slot, behaviour: Behaviour, tick: int) -> None:
        for tx in behaviour.messages() or ():
            slot.frame += 1
            slot.tx_pub.put(encode("tx", {  # type: ignore[union-attr]
                "v": 1, "id": slot.id, "frame": slot.frame, "medium": tx.medium,
                "dst": int(tx.dst), "data": bytes(tx.data), "tick": tick}))

    def _send_eval(self, slot: _Slot, tick: int, behaviour: Behaviour) -> None:
        values = behaviour.evaluate()
        if not values:
            return
        params = {str(k): _plain(v) for k, v in values.items()}
        slot.eval_pub.put(encode("eval", {  # type: ignore[union-attr]
            "v": 1, "id": slot.id, "tick": tick, "params": params}))

    def _rx_callback(self, slot: _Slot) -> Callable[[zenoh.Sample], None]:
        def on_rx(sample: zenoh.Sample) -> None:
            try:
                msg = decode("rx", sample.payload.to_bytes())
                if msg["id"] != slot.id:
                    raise ShoalError(f"rx.id: {msg['id']} does not match the key's id {slot.id}")
                if len(slot.inbox) >= INBOX_LIMIT:  # type: ignore[arg-type]
                    raise ShoalError(f"rx: {INBOX_LIMIT} frames wait for the next sense")
            except ShoalError as exc:
                self.drop("rx", str(exc))
                return
            slot.inbox.append(Rx.from_message(msg))  # type: ignore[union-attr]
        return on_rx

    def _error_callback(self, slot: _Slot) -> Callable[[zenoh.Sample], None]:
        def on_error(sample: zenoh.Sample) -> None:
            try:
                msg = decode("error", sample.payload.to_bytes())
                if msg["id"] != slot.id:
                    raise ShoalError(f"error.id: {msg['id']} does not match the key's id "
                                     f"{slot.id}")
            except ShoalError as exc:
                self.drop("error", str(exc))
                return
            slot.errors += 1
            if slot.errors <= REPORTED:
                print(f"agent {slot.id}: the world rejected a message: {msg['reason']}",
                      file=self.out, flush=True)
        return on_error

    def _on_clock(self, sample: zenoh.Sample) -> None:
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

    def world_gone(self) -> bool:
        """True when ``world/ctl`` gives no status, or one saying the world has stopped."""
        payload = encode("ctl_request", {"v": 1, "cmd": "status"})
        for reply in self.session.get(keys.ctl(self.sim), payload=payload, timeout=1.0):
            if reply.ok is None:
                continue
            try:
                status = decode("ctl_reply", reply.ok.payload.to_bytes()).get("status") or {}
            except ShoalError:
                return False
            stopped = status.get("started") and not status.get("running") \
                and not status.get("paused")
            return bool(stopped)
        return True

    def _serve_queue(self, wait: float) -> None:
        """Handle queued senses on this thread until none arrives within ``wait`` seconds."""
        get, get_nowait = self._queue.get, self._queue.get_nowait
        handle = self.handle_sense
        stop = self.stop_event
        try:
            item = get(timeout=wait)
        except queue.Empty:
            return
        while not stop.is_set():
            try:
                handle(*item)
            except Exception:  # noqa: BLE001 - reported and the host stops
                self.fail(f"agent {item[0].id}: {traceback.format_exc()}")
                return
            try:
                item = get_nowait()
            except queue.Empty:
                try:
                    item = get(timeout=wait)
                except queue.Empty:
                    return

    def _serve_channel(self, wait: float) -> None:
        """Handle senses from the ``sense/*`` channel on this thread for about ``wait`` seconds.

        A timer puts a session-local message on the wake key every ``wait`` seconds, which ends
        a blocking ``recv()`` so that the host's periodic checks run.
        """
        channel, by_key, handle = self._senses, self._slot_by_key, self.handle_sense
        wake_key, stop = self._wake_key, self.stop_event
        session = self.session

        def wake() -> None:
            try:
                session.put(wake_key, b"", allowed_destination=zenoh.Locality.SESSION_LOCAL)
            except Exception:  # noqa: BLE001, S110 - the session is closing
                pass

        timer = threading.Timer(wait, wake)
        timer.daemon = True
        timer.start()
        held: list[tuple[Any, bytes]] = []
        self._held = held
        try:
            while not stop.is_set():
                sample = channel.try_recv()
                if sample is None:
                    if held:
                        self._put_held()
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
                    self.fail(f"agent {slot.id}: {traceback.format_exc()}")
                    return
        finally:
            timer.cancel()
            self._put_held()
            self._held = None

    def _put_held(self) -> None:
        """Put the acts held back while more senses were queued (in the order they were made).

        A channel host holds each act until the channel is momentarily empty, then puts them
        together: a put into an idle Zenoh pipeline wakes its sending thread, which costs a put
        several times one in a burst (bench/README.md), and the world waits for all of a tick's
        acts anyway. No act waits longer than the host's next idle moment.
        """
        held = self._held
        if not held:
            return
        for publisher, data in held:
            publisher.put(data)
        held.clear()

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
                self._serve_queue(0.25)
            elif self.dispatch == "channel":
                self._serve_channel(0.25)
            elif self.stop_event.wait(0.25):
                break
            if self.stop_event.is_set():
                break
            if self._world_left():
                print(f"agents {self.id_text()}: the world is gone; stopping",
                      file=self.out, flush=True)
                break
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
            return self.world_gone()
        return False

    def id_text(self) -> str:
        ids = [slot.id for slot in self.slots]
        if len(ids) > 3 and ids == list(range(ids[0], ids[-1] + 1)):
            return f"{ids[0]}..{ids[-1]}"
        return ",".join(str(i) for i in ids)

    def close(self) -> None:
        """Undeclare the tokens (the world marks the agents dead), then everything else."""
        self.stop_event.set()
        for token in self._tokens:
            _undeclare(token)
        self._tokens = []
        for entity in self._host_entities:
            _undeclare(entity)
        if self.watch is not None:
            self.watch.close()
        for slot in self.slots:
            for entity in slot.entities:
                _undeclare(entity)
            slot.entities = []


def _tick_problem(tick: int, last: int, clock: int | None) -> str | None:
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


def _undeclare(entity: Any) -> None:
    try:
        entity.undeclare()
    except Exception:  # noqa: BLE001, S110 - already gone with the session
        pass


def _plain(value: Any) -> Any:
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
