"""The router's message logic, free of networking: tx in; rx, errors, links and events out.

:class:`RouterCore` is fed decoded-or-raw messages in the order the process receives them and
returns what to publish. It is single-threaded (the process serialises callbacks into one
queue) and deterministic: with the same seed, the same states and the same transmissions it
makes the same decisions, whatever the arrival order of frames within a tick.

Batching. Accepted frames are transmitted together when the next ``world/state`` arrives, one
batch per medium and tick, sorted by (tick, sender, frame): link evaluation is vectorised over
the batch and a modem's queue does not depend on arrival order.

Timing. Every transmission is stamped with the simulated time of the tick it was sent in: the
``tick`` field of the tx message when present (an extension of SPEC §4.11 the router accepts;
frames waiting for that tick's ``world/state`` are held), else the latest tick the router has
seen. Receptions are decided when the world's clock has passed their last bit by
``settle_ticks`` ticks (``[channel] settle_ticks``, default 1), so a frame of tick ``t`` that
reaches the router just after ``world/state`` of ``t + 1`` still counts as an interferer;
``rx.time`` is the exact arrival time of the last bit, not the tick at which it was published.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shoal import protocol
from shoal.errors import ProtocolError
from shoal.router import keyed, links, parallel
from shoal.router.config import ChannelConfig
from shoal.router.los import LineOfSight
from shoal.router.media import Surroundings
from shoal.router.payloads import Payloads
from shoal.router.schedule import Decisions, MediumSchedule
from shoal.router.sound import SoundSpeed
from shoal.router.tally import LinkTally

IDEAL_SNR_DB = 300.0  # what the ideal channel reports (no noise; SPEC floats must be finite)
_KEPT_TICKS = 512
_MAX_TICK_AHEAD = 10_000
_MAX_HELD = 100_000
_MAX_TICK_EVENTS = 1024
"""Rejections listed in one tick's events; the rest are counted in one ``rejected`` event."""
_MAX_HELD_BYTES = 64 << 20
"""Frames held for a later tick (or before the first state): at most this many, and this many
payload bytes (100 000 frames of 4 KiB each were allowed, 400 MB)."""


@dataclass
class Output:
    """What one input produced: ``rx`` and ``errors`` as ``(agent id, message)`` pairs."""

    rx: list[tuple[int, dict[str, Any]]] = field(default_factory=list)
    errors: list[tuple[int, dict[str, Any]]] = field(default_factory=list)
    links: dict[str, Any] | None = None
    events: dict[str, Any] | None = None

    def extend(self, other: Output) -> None:
        self.rx += other.rx
        self.errors += other.errors


@dataclass(frozen=True)
class _Frame:
    src: int
    frame: int
    medium: str
    dst: int
    data: bytes
    tick: int
    key: str


class RouterCore:
    """Channel state across ticks (see the module text)."""

    def __init__(
        self,
        channel: ChannelConfig,
        *,
        seed: int,
        los: LineOfSight | None,
        sound: SoundSpeed | None = None,
        settle_ticks: int | None = None,
    ) -> None:
        if channel.model != "ideal" and los is None:
            raise ValueError("a non-ideal channel needs the terrain's line of sight")
        self.channel = channel
        self.seed = int(seed)
        self.word = keyed.seed_word(self.seed)
        self.los = los
        self.sound = sound or SoundSpeed.fixed(1500.0)
        self.settle_ticks = channel.settle_ticks if settle_ticks is None else settle_ticks
        self.tick: int | None = None
        self.time = 0.0
        self.dt: float | None = None
        self.n = 0
        self.states: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}
        self.held: list[_Frame] = []
        self.early: list[tuple[str, int | None, Any]] = []
        self.held_bytes = 0  # payload bytes in held and early
        self.suppressed = 0  # rejections not listed in this tick's events (beyond the bound)
        self.payloads = Payloads()  # until their addressed receptions are decided
        self.outgoing: list[_Frame] = []
        self.tally = LinkTally(len(links.OUTCOMES))
        self.rejected = 0
        self.accepted = 0
        self._error_tick: dict[int, int] = {}
        self._tick_links: list[tuple[np.ndarray, ...]] = []
        self._tick_events: list[dict[str, Any]] = []
        self.around = Surroundings(los, self.sound, self.word, self.seed)
        self.schedules = {m: self._schedule(m) for m in channel.configs}

    # -- set-up --------------------------------------------------------------------------------

    def _schedule(self, medium: str) -> MediumSchedule:
        """The frames in flight on ``medium``, evaluated and decided by its :class:`Medium`."""
        model, cfg, around = self.channel.models[medium], self.channel.configs[medium], self.around

        def evaluate(tx, pos, alive):
            batch = links.Candidates.of(tx, pos, alive, around.seed_word)
            return model.evaluate(cfg, around, batch)

        def decide(rec, interference):
            return model.decide(cfg, rec, interference)

        longest = (cfg.overhead_bits + 8 * cfg.max_frame_bytes) / cfg.bit_rate
        return MediumSchedule(cfg.bit_rate, evaluate, decide, interference=cfg.interference,
                              half_duplex=cfg.half_duplex, longest_s=longest)

    # -- inputs --------------------------------------------------------------------------------

    def on_clock(self, msg: dict[str, Any]) -> None:
        """Remember the cycle length from a decoded ``clock`` message."""
        self.dt = float(msg["dt"])

    def on_state(self, msg: dict[str, Any]) -> Output:
        """A decoded ``world/state``: new positions and time; decide what has arrived."""
        tick, n = int(msg["tick"]), int(msg["n"])
        pos = protocol.unpack_array(msg["pos"], "<f8", (n, 3), "state.pos")
        alive = protocol.unpack_array(msg["alive"], "u1", (n,), "state.alive").astype(bool)
        if self.tick is not None and tick <= self.tick:
            return Output()  # a repeat or an old state
        self.tick, self.time, self.n = tick, float(msg["time"]), n
        self.states[tick] = (self.time, pos, alive)
        while (oldest := next(iter(self.states))) < tick - _KEPT_TICKS:  # kept in tick order
            del self.states[oldest]
        out = Output()
        early, self.early = self.early, []
        self.held_bytes -= sum(len(item[2]) for item in early)
        for item in early:
            out.extend(self.on_tx(*item))
        ready = [f for f in self.held if f.tick <= tick]
        self.held = [f for f in self.held if f.tick > tick]
        self.held_bytes -= sum(len(f.data) for f in ready)
        for frame in ready:
            out.extend(self._send(frame))
        settle_tick = tick - self.settle_ticks
        if settle_tick in self.states:
            now = self.states[settle_tick][0]
        else:
            now = self.time - self.settle_ticks * (self.dt or 0.0)
        filing = self._flush(now)
        for medium, schedule in self.schedules.items():
            out.extend(self._deliver(medium, schedule.settle(now)))
        for medium, batch, done in filing:  # the frames evaluated meanwhile
            self._filed(medium, batch, *done())
        out.links, out.events = self._tick_summary()
        return out

    def on_tx(self, key: str, key_id: int | None, payload: Any) -> Output:
        """A raw ``tx/<id>`` payload; bad input becomes a reason on ``error/<id>``."""
        if self.tick is None and self._room(len(self.early), payload):
            payload = protocol.to_bytes(payload)
            self.held_bytes += len(payload)
            self.early.append((key, key_id, payload))  # checked once the first state is in
            return Output()
        try:
            raw = protocol.codec.unpack("tx", payload, protocol.SPECS["tx"].max_size)
            msg = protocol.codec.validate("tx", raw)
            frame = self._check(key, key_id, raw, msg)
        except ProtocolError as exc:
            return self._reject(key, key_id, str(exc))
        self.accepted += 1
        if frame.tick > (self.tick if self.tick is not None else -1):
            if not self._room(len(self.held), frame.data):
                return self._reject(key, key_id, "tx.tick: too many frames wait for their tick")
            self.held_bytes += len(frame.data)
            self.held.append(frame)  # its tick's state has not arrived yet
            return Output()
        return self._send(frame)

    def _room(self, count: int, payload: Any) -> bool:
        size = len(payload) if isinstance(payload, (bytes, bytearray, memoryview)) else 8192
        return count < _MAX_HELD and self.held_bytes + size <= _MAX_HELD_BYTES

    # -- checks --------------------------------------------------------------------------------

    def _check(
        self, key: str, key_id: int | None, raw: dict[str, Any], msg: dict[str, Any]
    ) -> _Frame:
        src, dst, medium, data = msg["id"], msg["dst"], msg["medium"], msg["data"]
        if key_id is None:
            raise ProtocolError(f"tx: the key {key!r} carries no valid agent id")
        if src != key_id:
            raise ProtocolError(f"tx.id: {src} does not match the key's id {key_id}")
        if self.tick is None:
            raise ProtocolError("tx: the router has not seen the world's state yet")
        if src >= self.n:
            raise ProtocolError(f"tx.id: unknown agent {src} (agents are 0..{self.n - 1})")
        if medium not in self.channel.media:
            raise ProtocolError(
                f"tx.medium: {medium!r} is not carried by the channel model "
                f"{self.channel.model!r} (media: {', '.join(self.channel.media)})"
            )
        if dst >= self.n:
            raise ProtocolError(f"tx.dst: unknown destination {dst} (agents are 0..{self.n - 1},"
                                " -1 broadcasts)")
        if dst == src:
            raise ProtocolError(f"tx.dst: agent {src} cannot send to itself")
        limit = self.channel.frame_limit_bytes(medium)
        if len(data) > limit:
            raise ProtocolError(f"tx.data: {len(data)} bytes exceed the {medium} modem's "
                                f"max_frame_bytes of {limit}")
        tick = raw.get("tick", self.tick)
        if type(tick) is not int or tick < 0 or tick > self.tick + _MAX_TICK_AHEAD:
            raise ProtocolError(f"tx.tick: expected a tick 0..{self.tick + _MAX_TICK_AHEAD}, "
                                f"got {tick!r}")
        return _Frame(src, int(msg["frame"]), medium, dst, bytes(data), tick, key)

    def _reject(self, key: str, key_id: int | None, reason: str) -> Output:
        self.rejected += 1
        event: dict[str, Any] = {"type": "rejected", "key": key, "reason": reason[:1024]}
        out = Output()
        if key_id is not None and key_id < self.n:  # an unknown id: no id, no one to tell
            event["id"] = key_id  # (SPEC §6; readers drop events naming no agent)
            tick = self.tick if self.tick is not None else 0
            if self._error_tick.get(key_id) != tick:  # one error per agent per tick
                self._error_tick[key_id] = tick
                out.errors.append((key_id, {"id": key_id, "tick": tick, "key": key[:512],
                                            "reason": reason[:1024]}))
        if len(self._tick_events) < _MAX_TICK_EVENTS:
            self._tick_events.append(event)
        else:  # a flood while no state comes (a paused world): counted, not kept
            self.suppressed += 1
        return out

    # -- sending and delivering ----------------------------------------------------------------

    def _state_at(self, tick: int) -> tuple[float, np.ndarray, np.ndarray]:
        if tick in self.states:
            return self.states[tick]
        older = [t for t in self.states if t <= tick]
        return self.states[max(older) if older else min(self.states)]

    def _send(self, f: _Frame) -> Output:
        time_sent, pos, alive = self._state_at(f.tick)
        if not alive[f.src]:
            return self._reject(f.key, f.src, f"tx: agent {f.src} is dead")
        if f.dst >= 0 and not alive[f.dst]:
            self._record(np.array([f.src]), np.array([f.dst]), np.array([links.DEAD]),
                         np.array([-math.inf]))
        if self.channel.model == "ideal":
            return self._send_ideal(f, time_sent, alive)
        self.outgoing.append(f)  # transmitted with its tick's batch before the next decisions
        return Output()

    def _flush(self, now: float) -> list[tuple[str, list[_Frame], Callable]]:
        """Transmit the frames accepted since the last state, one batch per medium and tick.

        Sorted by (tick, sender, frame), so a modem's queue does not depend on arrival order.
        When every frame was sent at or after the settle time ``now`` and has bits (the usual
        case: frames of the last tick), no reception of them can be decided at ``now`` or
        interfere with one that is, so many of them are evaluated on a worker thread while the
        receptions due are decided; returns what files them then (else they are filed here).
        """
        frames = sorted(self.outgoing, key=lambda f: (f.tick, f.src, f.frame))
        self.outgoing = []
        groups: dict[tuple[str, int], list[_Frame]] = {}
        for f in frames:
            groups.setdefault((f.medium, f.tick), []).append(f)
        batches = []
        for (medium, tick), batch in sorted(groups.items(), key=lambda g: (g[0][1], g[0][0])):
            cfg = self.channel.configs[medium]
            time_sent, pos, alive = self._state_at(tick)
            tx = links.Transmissions(
                src=np.array([f.src for f in batch], np.int64),
                frame=np.array([f.frame for f in batch], np.int64),
                dst=np.array([f.dst for f in batch], np.int64),
                bits=np.array([cfg.overhead_bits + 8 * len(f.data) for f in batch], np.int64),
                start_s=np.full(len(batch), time_sent),
            )  # fmt: skip
            batches.append((medium, batch, tx, pos, alive))
        if parallel.worth(len(frames) * self.n) and all(
                tx.start_s[0] >= now and tx.bits.min() > 0
                and hasattr(self.schedules[m], "begin_transmit") for m, _, tx, _, _ in batches):
            return [(m, batch, self.schedules[m].begin_transmit(tx, pos, alive, now))
                    for m, batch, tx, pos, alive in batches]
        for medium, batch, tx, pos, alive in batches:
            self._filed(medium, batch, *self.schedules[medium].transmit(tx, pos, alive))
        return []

    def _filed(self, medium: str, batch: list[_Frame], serials: np.ndarray,
               addressed: np.ndarray) -> None:
        """Keep the payloads of a transmitted batch until its receptions are decided."""
        self.payloads.file(medium, serials, addressed, [f.data for f in batch])

    def _send_ideal(self, f: _Frame, time_sent: float, alive: np.ndarray) -> Output:
        receivers = [f.dst] if f.dst >= 0 else [int(r) for r in np.flatnonzero(alive)]
        receivers = [r for r in receivers if r != f.src and alive[r]]
        out = Output()
        for r in receivers:
            out.rx.append((r, {
                "id": r, "src": f.src, "frame": f.frame, "medium": f.medium, "data": f.data,
                "time_sent": time_sent, "time": time_sent, "snr_db": IDEAL_SNR_DB,
                "level_db": 0.0, "corrupted": False,
            }))  # fmt: skip
        n = len(receivers)
        self._record(np.full(n, f.src), np.array(receivers, dtype=np.int64),
                     np.full(n, links.DELIVERED), np.full(n, IDEAL_SNR_DB))
        return out

    def _deliver(self, medium: str, d: Decisions) -> Output:
        out = Output()
        if d.size == 0:
            return out
        self._record(d.src, d.dst, d.outcome, d.snr_db)
        model, cfg = self.channel.models[medium], self.channel.configs[medium]
        for k in np.flatnonzero(d.delivered):
            data = self.payloads.get(medium, int(d.serial[k]))
            corrupted = bool(d.outcome[k] == links.CORRUPTED)
            if corrupted:
                data = model.corrupt(cfg, data, float(d.snr_db[k]), self.seed, int(d.src[k]),
                                     int(d.dst[k]), int(d.frame[k]))
            out.rx.append((int(d.dst[k]), {
                "id": int(d.dst[k]), "src": int(d.src[k]), "frame": int(d.frame[k]),
                "medium": medium, "data": data, "time_sent": float(d.time_sent[k]),
                "time": float(d.time[k]), "snr_db": float(d.snr_db[k]),
                "level_db": float(d.level_db[k]), "corrupted": corrupted,
            }))  # fmt: skip
        self.payloads.decided(medium, d.serial)
        return out

    # -- counting ------------------------------------------------------------------------------

    def _record(self, src, dst, outcome, snr) -> None:
        if len(src) == 0:
            return
        self._tick_links.append((np.asarray(src), np.asarray(dst), np.asarray(outcome),
                                 np.asarray(snr, dtype=np.float64)))
        self.tally.add(self.n, src, dst, outcome)

    def _tick_summary(self) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
        link_msg = events_msg = None
        events, self._tick_events = self._tick_events, []
        if self.suppressed:
            events.append({"type": "rejected", "key": "*", "reason": "more rejections",
                           "count": self.suppressed})
            self.suppressed = 0
        if self._tick_links:
            src, dst, outcome, snr = (np.concatenate(c) for c in zip(*self._tick_links,
                                                                     strict=True))
            self._tick_links = []
            delivered = (outcome == links.DELIVERED) | (outcome == links.CORRUPTED)
            snr = np.where(np.isfinite(snr), snr, -999.0)
            link_msg = {
                "tick": self.tick, "time": self.time,
                "src": protocol.pack_array(src, "<i4"), "dst": protocol.pack_array(dst, "<i4"),
                "snr_db": protocol.pack_array(snr, "<f8"),
                "delivered": protocol.pack_array(delivered, "u1"),
            }  # fmt: skip
            by = np.bincount(outcome.astype(np.int64), minlength=len(links.OUTCOMES))
            events.insert(0, {"type": "links", **{name: int(by[i]) for i, name in
                                                  enumerate(links.OUTCOMES)}})
        if events:
            events_msg = {"tick": self.tick or 0, "time": self.time, "events": events}
        return link_msg, events_msg

    def stats(self) -> dict[str, Any]:
        """Cumulative counts per link: ``{src, dst, counts (L × outcomes), outcomes}``."""
        src, dst, counts = self.tally.table()
        return {
            "v": protocol.VERSION, "tick": self.tick or 0, "outcomes": list(links.OUTCOMES),
            "src": protocol.pack_array(src, "<i4"), "dst": protocol.pack_array(dst, "<i4"),
            "counts": protocol.pack_array(counts, "<i8"), "rejected": self.rejected,
            "accepted": self.accepted,
        }  # fmt: skip
