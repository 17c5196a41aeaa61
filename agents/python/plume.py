"""The Explorer's plume-tracking variant: up the current and the concentration, to the source.

The paper's motivating task (DISCOVERY §1: "tracking oil spills to their sources"). A leak's
plume is carried downstream by the current, so its source lies up-current, and inside the plume
the concentration rises towards it. A plume's concentration falls off far faster across it than
along it, so climbing the concentration alone mostly zig-zags across the plume; the tracker
therefore climbs the gradient *against the current*, the strategy of the moth-inspired plume
tracers flown on AUVs (Li, Farrell et al. 2006):

- **current**: the water's velocity is ``flow`` (the water relative to the body) plus ``dvl``
  (the body over the seabed), turned to a bearing with the compass and smoothed (weight
  ``current_smoothing``); without both sensors, or in still water, there is no up-current and
  the tracker falls back to the Explorer's turn-and-climb on the concentration;
- **surge**: in the plume (``field`` ≥ ``detect``), swim up-current at ``thrust``, ``zigzag``
  degrees to one side; when the concentration starts to fall (its log-rate over ``window``
  seconds, a least-squares slope, drops below −``rise``) the tracker is leaving the plume's
  core on that side and switches to the other (not sooner than ``leg`` seconds after the last
  switch);
- **cast**: no plume for ``lost_after`` seconds: swim across the current at ``cast_thrust``,
  switching sides after legs of ``cast_leg`` seconds that grow by one ``cast_leg`` each time,
  while the current carries it back down to where the plume was.

Vertically it holds ``altitude`` above the seabed as the Explorer does (a seabed leak's plume
hugs the seabed). It needs no position and knows neither the leak nor the current beforehand.

Parameters beyond the Explorer's (which it all accepts; defaults in brackets): ``field``
["dissolved", or "chemical"], ``detect`` [0.01, in the field's unit: 5 σ of the default
dissolved sensor], ``window`` [3.0 s], ``rise`` [0.003 1/s], ``zigzag`` [25°], ``leg``
[3.0 s], ``lost_after`` [5.0 s], ``cast_thrust`` [0.5], ``cast_leg`` [4.0 s],
``current_smoothing`` [0.05], ``steer`` [2.0, yaw command per radian of heading error];
``emit`` defaults to false.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from typing import Any

from shoal.agents.behaviour import Action, AgentInfo, Reading, read_params
from shoal.agents.explorer import Explorer

FIELDS = ("dissolved", "chemical")
MIN_CURRENT = 0.02  # m/s: slower than this, the current gives no direction


class PlumeTracker(Explorer):
    """Up-current, up-gradient plume tracker; see the module docstring."""

    TRACKING_PARAMS: dict[str, Any] = {
        "field": "dissolved", "detect": 0.01, "window": 3.0, "rise": 0.003, "zigzag": 25.0,
        "leg": 3.0, "lost_after": 5.0, "cast_thrust": 0.5, "cast_leg": 4.0,
        "current_smoothing": 0.05, "steer": 2.0}
    """The params beside the Explorer's, with their defaults (``zigzag`` in degrees)."""
    accepts = (*Explorer.accepts, *TRACKING_PARAMS)

    def setup(self, info: AgentInfo) -> None:
        p = {"emit": False, **info.params}
        super().setup(replace(info, params=p))
        read_params(self, p, self.TRACKING_PARAMS)
        if self.field not in FIELDS:
            raise ValueError(f"params.field: expected one of {FIELDS}, got {self.field!r}")
        self.slope_threshold = self.rise
        self.zigzag = math.radians(self.zigzag)
        if not self.detect > 0 or not self.window > 0:
            raise ValueError("params.detect and params.window: expected numbers > 0")
        self.history: deque[tuple[float, float]] = deque()
        self.concentration: float | None = None
        self.plume_slope: float | None = None
        self.current: tuple[float, float] | None = None  # smoothed, world frame (east, north)
        self.side, self.switched, self.seen = 1.0, -math.inf, -math.inf
        self.casts = 0
        self.state = "cast"

    # -- perception --------------------------------------------------------------------------
    def observe(self, reading: Reading) -> tuple[float | None, float | None]:
        """Depth and seabed as the Explorer; the concentration's log-rate; the current."""
        rate, _ = super().observe(reading)  # depth, the seabed below (its slope is not used)
        c = reading.get(self.field)
        self.concentration = c
        now = reading.time
        if c is not None:
            if c >= self.detect:
                self.seen = now
                self.history.append((now, math.log(c)))
            else:
                self.history.clear()  # out of the plume: no slope until a window inside it
            while self.history and self.history[0][0] <= now - self.window:
                self.history.popleft()
            full = len(self.history) >= 3 and now - self.history[0][0] >= self.window / 2
            self.plume_slope = log_rate(self.history) if full else None
        self.slope = self.plume_slope
        self.sense_current(reading)
        return rate, self.plume_slope

    def sense_current(self, reading: Reading) -> None:
        """Smooth the current's world-frame velocity from ``flow + dvl`` and the compass."""
        flow, over_ground, compass = (reading.get(k) for k in ("flow", "dvl", "compass"))
        if flow is None or over_ground is None or compass is None:
            return
        fx, fy = flow[0] + over_ground[0], flow[1] + over_ground[1]  # body frame
        h = math.radians(90.0 - compass)  # heading, CCW from east
        east = fx * math.cos(h) - fy * math.sin(h)
        north = fx * math.sin(h) + fy * math.cos(h)
        if self.current is None:
            self.current = (east, north)
        else:
            w = self.current_smoothing
            self.current = (self.current[0] + w * (east - self.current[0]),
                            self.current[1] + w * (north - self.current[1]))

    # -- decision ----------------------------------------------------------------------------
    def act(self, reading: Reading) -> Action:
        rate, slope = self.observe(reading)
        compass = reading.get("compass")
        upstream = self.upstream()
        if upstream is None or compass is None:  # no current to go against: the Explorer's climb
            return self.climb(reading, rate, slope)
        forward, target = self.plan(reading.time, slope, upstream)
        heading = math.radians(90.0 - compass)
        error = (target - heading + math.pi) % (2.0 * math.pi) - math.pi
        yaw = max(-1.0, min(1.0, self.steer * error))
        return Action(thrust=(forward, 0.0, self.vertical(rate)), fins=(yaw, 0.0),
                      emit=self.emit)

    def upstream(self) -> float | None:
        """The up-current bearing (rad, CCW from east), or None in (nearly) still water."""
        if self.current is None or math.hypot(*self.current) < MIN_CURRENT:
            return None
        return math.atan2(-self.current[1], -self.current[0])

    def plan(self, now: float, slope: float | None, upstream: float) -> tuple[float, float]:
        """Forward thrust and the bearing to hold: surge up-current, or cast across it."""
        if now - self.seen <= self.lost_after:
            if self.state != "surge":
                self.state, self.casts = "surge", 0
            falling = slope is not None and slope < -self.rise
            if falling and now - self.switched >= self.leg:
                self.side, self.switched = -self.side, now
            return self.thrust, upstream + self.side * self.zigzag
        if self.state != "cast":
            self.state, self.switched, self.casts = "cast", now, 0
        if now - self.switched >= self.cast_leg * (1 + self.casts):
            self.side, self.switched, self.casts = -self.side, now, self.casts + 1
        return self.cast_thrust, upstream + self.side * math.pi / 2

    def evaluate(self) -> dict[str, Any]:
        values = super().evaluate()
        if self.concentration is not None:
            values["concentration"] = self.concentration
        return values


def log_rate(samples: deque[tuple[float, float]]) -> float:
    """Least-squares slope of ``(t, ln c)`` samples (1/s)."""
    n = len(samples)
    mean_t = sum(t for t, _ in samples) / n
    mean_y = sum(y for _, y in samples) / n
    spread = sum((t - mean_t) ** 2 for t, _ in samples)
    return sum((t - mean_t) * (y - mean_y) for t, y in samples) / spread if spread else 0.0
