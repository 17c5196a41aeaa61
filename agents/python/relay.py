"""Multi-hop acoustic relaying: seabed nodes pass their readings, hop by hop, to a gateway.

A moored sensor field reports to a gateway (a surface buoy or a shore cable) that only its
nearest nodes can hear: the far nodes' readings must be carried by the nodes in between. The
nodes route along a hop gradient, as sensor networks commonly do:

- the :class:`Gateway` broadcasts a beacon every ``interval`` simulated seconds at level 0;
- every frame carries its sender's *level*, its distance to the gateway in hops (255: not
  known yet); a :class:`Relay` node's level is one more than the lowest level it has heard
  over a reliable link (a frame received ``min_snr`` dB or more above the noise: a link that
  barely works once would route the reports into a gap);
- each node broadcasts its own reading every ``interval`` s (offset by its id, so neighbours do
  not all talk at once) and forwards, once, each report it hears from a node farther from the
  gateway than itself (a higher level) that has made fewer than ``max_hops`` hops; each frame
  goes out ``repeats`` times (default once; receivers ignore duplicates). Reports so flow
  downhill to the gateway instead of flooding the whole field.

At most one frame leaves a node every ``gap`` simulated seconds: an acoustic modem is
half-duplex and slow, and frames that overlap at a receiver interfere. The gateway counts the
distinct reports that reached it and how many hops each took.

A frame is 19 bytes, little-endian: type (u8: 1 report, 2 beacon), origin id (i32), sequence
number (i32), hops (u8), the sender's level (u8), temperature (f32, °C, NaN when not sensed),
pressure (f32, dbar, NaN likewise). A corrupted or truncated frame is dropped, as a real
modem's failed checksum would.

Evaluation mode: a node reports ``level``, ``sent`` (its own reports), ``forwarded`` and
``heard``; the gateway ``received`` (distinct reports), ``origins`` (distinct nodes heard
from), ``mean_hops`` and ``max_hops``. The ``relay`` scenario runs them.
"""

from __future__ import annotations

import struct
from collections import deque
from typing import Any

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Reading, Rx, Tx, param, read_params

FRAME = struct.Struct("<BiiBBff")
REPORT, BEACON = 1, 2
UNKNOWN = 255  # level of a node that has not heard the gradient yet


def pack_frame(kind: int, origin: int, seq: int, hops: int, level: int,
               temperature: float | None = None, pressure: float | None = None) -> bytes:
    """One frame (None readings travel as NaN)."""
    nan = float("nan")
    return FRAME.pack(kind, origin, seq, min(hops, 255), min(level, UNKNOWN),
                      nan if temperature is None else temperature,
                      nan if pressure is None else pressure)


def unpack_frame(data: bytes) -> tuple[int, int, int, int, int, float, float] | None:
    """(type, origin, seq, hops, level, temperature, pressure); None for a malformed frame."""
    if len(data) != FRAME.size:
        return None
    frame = FRAME.unpack(data)
    return frame if frame[0] in (REPORT, BEACON) else None


class Relay(Behaviour):
    """Report, and forward downhill what farther neighbours report; see the module docstring."""

    PARAMS: dict[str, Any] = {"interval": 2.0, "gap": 0.25, "max_hops": 8, "min_snr": 10.0,
                              "repeats": 1}
    """Each param with its default, as the module text lists."""
    accepts = tuple(PARAMS)

    def setup(self, info: AgentInfo) -> None:
        read_params(self, info.params, self.PARAMS)
        if not (self.interval > 0 and self.gap >= 0 and self.max_hops >= 1
                and self.repeats >= 1):
            raise ValueError("params: expected interval > 0, gap >= 0, max_hops >= 1 and "
                             "repeats >= 1")
        self.next_report = (info.id % 8) * self.interval / 8.0  # staggered by id
        self.next_send = 0.0
        self.seq = 0
        self.level = UNKNOWN
        self.queue: deque[tuple[int, int, int, int, float, float]] = deque()
        self.seen: set[tuple[int, int]] = set()
        self.now = 0.0
        self.sent = self.forwarded = self.heard = 0

    def act(self, reading: Reading) -> Action:
        self.now = reading.time
        if reading.time >= self.next_report:
            self.next_report += self.interval
            nan = float("nan")
            self._send((REPORT, self.info.id, self.seq, 0, reading.get("temperature", nan),
                        reading.get("pressure", nan)))
            self.seen.add((self.info.id, self.seq))
            self.seq += 1
            self.sent += 1
        return Action(emit=False)

    def on_message(self, rx: Rx) -> None:
        frame = None if rx.corrupted else unpack_frame(rx.data)
        if frame is None:
            return
        self.heard += 1
        kind, origin, seq, hops, level = frame[:5]
        if level < UNKNOWN and rx.snr_db >= self.min_snr:
            self.level = min(self.level, level + 1)
        if kind != REPORT or (origin, seq) in self.seen or hops + 1 >= self.max_hops:
            return
        if self.level == UNKNOWN or level <= self.level:
            return  # not from farther away than us: someone else carries it, or it is ours
        self.seen.add((origin, seq))
        self._send((REPORT, origin, seq, hops + 1, frame[5], frame[6]))
        self.forwarded += 1

    def _send(self, frame: tuple[int, int, int, int, float, float]) -> None:
        """Queue ``frame`` ``repeats`` times (a lost copy is likely; duplicates are ignored)."""
        self.queue.extend([frame] * self.repeats)

    def messages(self) -> list[Tx]:
        if not self.queue or self.now < self.next_send:
            return []
        self.next_send = self.now + self.gap
        kind, origin, seq, hops, temperature, pressure = self.queue.popleft()
        data = pack_frame(kind, origin, seq, hops, self.level, temperature, pressure)
        return [Tx(data, dst=-1, medium="acoustic")]

    def evaluate(self) -> dict[str, Any]:
        return {"state": "relaying" if self.queue else "idle", "level": self.level,
                "sent": self.sent, "forwarded": self.forwarded, "heard": self.heard,
                "queued": len(self.queue)}


class Gateway(Behaviour):
    """Beacon the gradient's level 0 (and ping); collect the reports; forward nothing."""

    accepts = ("interval",)

    def setup(self, info: AgentInfo) -> None:
        self.interval = param(info.params, "interval", 2.0)
        if not self.interval > 0:
            raise ValueError("params.interval: expected a positive number")
        self.next_beacon = 0.0
        self.now = 0.0
        self.beacons = 0
        self.reports: dict[tuple[int, int], int] = {}  # (origin, seq) -> hops of first copy
        self.latest: dict[int, tuple[float, float]] = {}

    def act(self, reading: Reading) -> Action:
        self.now = reading.time
        return Action(emit=True)  # its pinger marks it for whoever carries a signal sensor

    def messages(self) -> list[Tx]:
        if self.now < self.next_beacon:
            return []
        self.next_beacon = self.now + self.interval
        self.beacons += 1
        return [Tx(pack_frame(BEACON, self.info.id, self.beacons, 0, 0), dst=-1,
                   medium="acoustic")]

    def on_message(self, rx: Rx) -> None:
        frame = None if rx.corrupted else unpack_frame(rx.data)
        if frame is None or frame[0] != REPORT:
            return
        _, origin, seq, hops, _, temperature, pressure = frame
        self.reports.setdefault((origin, seq), hops + 1)
        self.latest[origin] = (temperature, pressure)

    def evaluate(self) -> dict[str, Any]:
        hops = list(self.reports.values())
        mean = sum(hops) / len(hops) if hops else 0.0
        return {"state": "collecting", "received": len(self.reports),
                "origins": len({o for o, _ in self.reports}), "mean_hops": mean,
                "max_hops": max(hops, default=0), "beacons": self.beacons}
