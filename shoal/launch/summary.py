"""What happened in a run, told at its end: the launcher's tally of events, deliveries and metrics.

The launcher's own Zenoh session follows three streams of **its own run** (its world's endpoint
only, so another run's lines can never appear here):

- ``world/events``: deaths (and which of them the launcher's faults or someone else's
  ``shoal kill`` caused), dockings, collisions, lockstep timeouts, rejected messages;
- ``router/events``: each tick's ``links`` counts, summed into deliveries and losses by cause;
- ``metrics``: the analyzer's latest values, of which the headline ones (no per-agent names)
  are shown.

:meth:`RunTally.lines` turns them, with the world's final status, into the summary.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Mapping
from typing import Any

import msgpack

HEADLINE = ("alive", "range_ratio.mean", "range_ratio.closest", "range_ratio.mean_after",
            "connectivity.largest_fraction", "connectivity.components", "entropy.state",
            "spatial_entropy.normalised")
"""Metric names shown in the summary when the run has them (in this order)."""


def _unpack(sample: Any) -> Any:
    try:
        return msgpack.unpackb(sample.payload.to_bytes())
    except Exception:  # noqa: BLE001 - a bad message is not the summary's to judge
        return None


def _events(sample: Any) -> list[Mapping[str, Any]]:
    """The event maps of one ``events`` message (none for a malformed one)."""
    msg = _unpack(sample)
    events = msg.get("events") if isinstance(msg, Mapping) else None
    return [e for e in events if isinstance(e, Mapping)] if isinstance(events, list) else []


class RunTally:
    """Counts of one run's events (Zenoh callbacks add, the launcher reads at the end)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.events: Counter[str] = Counter()
        self.deaths: list[int] = []
        self.links: Counter[str] = Counter()
        self.metrics: dict[str, float | None] = {}
        self.metrics_tick = -1

    def on_world_events(self, sample: Any) -> None:
        events = _events(sample)
        with self._lock:
            for event in events:
                kind = str(event.get("type"))
                self.events[kind] += 1
                if kind == "death" and isinstance(event.get("id"), int):
                    self.deaths.append(int(event["id"]))

    def on_router_events(self, sample: Any) -> None:
        links = [e for e in _events(sample) if e.get("type") == "links"]
        with self._lock:
            for event in links:
                for name, n in event.items():
                    if name != "type" and isinstance(n, int):
                        self.links[name] += n

    def on_metrics(self, sample: Any) -> None:
        msg = _unpack(sample)
        if not isinstance(msg, Mapping) or not isinstance(msg.get("values"), Mapping):
            return
        with self._lock:
            if int(msg.get("tick", -1)) >= self.metrics_tick:
                self.metrics_tick = int(msg.get("tick", -1))
                self.metrics = dict(msg["values"])

    def lines(self, *, killed: Mapping[int, str], router: bool) -> list[str]:
        """Deaths and kills, dockings, deliveries and losses, headline metrics."""
        with self._lock:
            deaths = sorted(set(self.deaths))
            out = []
            by_us = [i for i in deaths if i in killed]
            others = [i for i in deaths if i not in killed]
            text = f"deaths {len(deaths)}"
            if deaths:
                causes = _spans([(i, killed[i]) for i in by_us])
                causes += _spans([(i, "process ended") for i in others])
                text += ": " + ", ".join(causes)
            out.append(text)
            docks = self.events.get("dock", 0)
            out.append(f"dockings {docks}, collisions {self.events.get('collision', 0)}, "
                       f"lockstep timeouts {self.events.get('lockstep_timeout', 0)}, rejected "
                       f"messages {self.events.get('rejected', 0)}")
            if router:
                delivered = self.links.get("delivered", 0)
                lost = {k: v for k, v in self.links.items() if k != "delivered" and v}
                loss = ", ".join(f"{k} {v}" for k, v in sorted(lost.items())) or "none"
                out.append(f"messages: {delivered} delivered, {sum(lost.values())} lost "
                           f"({loss})")
            shown = [f"{name} {_num(self.metrics[name])}" for name in HEADLINE
                     if self.metrics.get(name) is not None]
            if shown:
                out.append(f"metrics at tick {self.metrics_tick}: " + ", ".join(shown))
        return out


def _spans(deaths: list[tuple[int, str]]) -> list[str]:
    """``"4 (cause)"``, or ``"1-2500 (cause)"`` for consecutive ids of one cause.

    A host of thousands of agents that ends is then one line, not thousands of ids.
    """
    out: list[list] = []
    for i, cause in deaths:
        if out and out[-1][1] == i - 1 and out[-1][2] == cause:
            out[-1][1] = i
        else:
            out.append([i, i, cause])
    return [f"{a} ({cause})" if a == b else f"{a}-{b} ({cause})" for a, b, cause in out]


def _num(value: float | None) -> str:
    return "undefined" if value is None else f"{value:.3g}"
