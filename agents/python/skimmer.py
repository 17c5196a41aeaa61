"""A Skimmer: surface, find the slick with the slick sensor, and skim it (DISCOVERY §1, "skimming").

The behaviour of the containment scenario's vehicles (scenarios/oil_containment.toml). It needs
the kind's skimmer (``skim_rate`` > 0; ``skim_depth`` comes in ``kind_params``) and the
``pressure``, ``compass`` and ``slick`` sensors; it knows neither the leak nor the wind.

- **surface**: deeper than ``skim_depth`` (the depth the skimmer works at), climb at ``climb``;
- **search** (at the surface, no oil): a square spiral about where it surfaced or last lost the
  oil, legs of ``search_leg`` × k seconds at ``search_thrust`` (k = 1, 1, 2, 2, 3, 3, ...), so
  it sweeps ever wider rings until it meets oil;
- **skim** (the slick sensor reads ≥ ``detect``): the skimmer is on, the vehicle moves on at
  ``skim_thrust``; when the thickness it reads has fallen over the last ``window`` seconds (a
  least-squares slope of its log below −``fall`` 1/s) it is leaving the oil on that side, so it
  turns by ``turn`` degrees, alternating sides, not sooner than ``window`` s after the last
  turn (a klinokinesis that keeps it inside the patch as the patch drifts);
- **lost**: no oil for ``lost_after`` s since it last read some: it turns back once (the oil
  drifted past) and, still nothing after another ``lost_after`` s, searches again from there.

Parameters (``[[agents]] params``; defaults in brackets): ``detect`` [1e-7 m; keep it well
above the slick sensor's noise], ``climb`` [1.0], ``search_thrust`` [0.8], ``search_leg``
[4.0 s], ``skim_thrust`` [0.3], ``window`` [2.0 s], ``fall`` [0.05 1/s], ``turn`` [120°],
``lost_after`` [3.0 s], ``hold`` [0.3, the upward thrust that keeps it at the surface].
``evaluate`` reports its ``state`` and the ``skimming`` share of its ticks.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Reading, read_params
from shoal.agents.navigation import depth_from_pressure, heading_from_compass
from shoal.agents.plume import log_rate


class Skimmer(Behaviour):
    """Surface, spiral-search for the slick, skim while klinokinesis keeps it in the oil."""

    PARAMS: dict[str, Any] = {
        "detect": 1e-7, "climb": 1.0, "search_thrust": 0.8, "search_leg": 4.0, "skim_thrust": 0.3,
        "window": 2.0, "fall": 0.05, "turn": 120.0, "lost_after": 3.0, "hold": 0.3}
    """Each param with its default, as the module text lists (``turn`` in degrees)."""
    accepts = tuple(PARAMS)

    def setup(self, info: AgentInfo) -> None:
        p = info.params
        if not float(info.kind_params.get("skim_rate", 0.0)) > 0.0:
            raise ValueError(f"kind {info.kind!r} carries no skimmer (skim_rate = 0): give it "
                             "skim_rate > 0 in [kinds.<name>]")
        self.surface_depth = float(info.kind_params.get("skim_depth", 1.0))
        read_params(self, p, self.PARAMS)
        self.turn = math.radians(self.turn)
        if not (self.detect > 0 and self.window > 0 and self.search_leg > 0):
            raise ValueError("params.detect, params.window, params.search_leg: expected > 0")
        self.state = "surface"
        self.course = 0.0  # world-frame direction of travel, rad CCW from east
        self.history: deque[tuple[float, float]] = deque()
        self.seen = -math.inf  # last time it read oil
        self.turned = -math.inf
        self.side = 1.0
        self.leg_started, self.legs = 0.0, 0
        self.ticks = self.skim_ticks = 0

    def act(self, reading: Reading) -> Action:
        self.ticks += 1
        now = reading.time
        pressure, compass = reading.get("pressure"), reading.get("compass")
        if pressure is None or compass is None:
            return Action()  # blind this tick: no thrust
        heading = heading_from_compass(compass)
        if depth_from_pressure(pressure) > self.surface_depth:
            self.state = "surface"
            return Action(thrust=(0.0, 0.0, self.climb))
        thickness = reading.get("slick", 0.0)
        if thickness >= self.detect:
            return self._skim(now, heading, thickness)
        self.history.clear()
        if now - self.seen < self.lost_after:
            return self._go(heading, self.skim_thrust)  # a moment's gap: keep on
        if self.state == "skim":  # just lost it: turn back once, for the oil drifted past
            self.state, self.course = "lost", self.course + math.pi
            self.seen = now
        elif self.state != "search":
            self.state, self.leg_started, self.legs = "search", now, 0
        if self.state == "search" and now - self.leg_started >= self.search_leg * (
                1 + self.legs // 2):
            self.course += math.pi / 2
            self.leg_started, self.legs = now, self.legs + 1
        return self._go(heading, self.search_thrust)

    def _skim(self, now: float, heading: float, thickness: float) -> Action:
        """In the oil: skim, and turn when the thickness has been falling for a window."""
        self.state, self.seen = "skim", now
        self.skim_ticks += 1
        self.history.append((now, math.log(thickness)))
        while self.history and self.history[0][0] <= now - self.window:
            self.history.popleft()
        full = len(self.history) >= 3 and now - self.history[0][0] >= self.window / 2
        if full and now - self.turned >= self.window and log_rate(self.history) < -self.fall:
            self.course += self.side * self.turn
            self.side, self.turned = -self.side, now
            self.history.clear()
        action = self._go(heading, self.skim_thrust)
        action.skim = True
        return action

    def _go(self, heading: float, thrust: float) -> Action:
        """Thrust ``thrust`` along the world course (in the body frame) and hold the surface."""
        rel = self.course - heading
        return Action(thrust=(thrust * math.cos(rel), thrust * math.sin(rel), self.hold))

    def evaluate(self) -> dict[str, Any]:
        return {"state": self.state,
                "skimming": self.skim_ticks / self.ticks if self.ticks else 0.0}
