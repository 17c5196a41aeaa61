"""The paper's Explorer (DISCOVERY §3): seek the shallowest point of the local terrain, emitting.

The Explorer hill-climbs the seabed with its own sensors only: depth from the pressure sensor,
heading and pitch from the compass, and two sonar beams in the vertical plane of the heading —
straight down (``sonar_down``, default beam 2 of docs/sensors.md's default set) and 45° ahead-
down (``sonar_ahead_down``, beam 1). Each beam's echo gives a seabed point: at range ``r`` along a
beam of elevation ``e`` (body elevation plus pitch) the seabed lies ``r·sin(e)`` below the body
and ``r·cos(e)`` ahead of it, and the body is at ``z = -depth``. The slope of the seabed along the
heading is the difference of the two seabed heights over their horizontal separation (smoothed
by an exponential moving average, weight ``smoothing``):

- **climb**: the seabed rises ahead (slope > ``slope_threshold``): cruise forward (``thrust``);
- **turn**: otherwise, turn with the fins (``turn``) at a slow forward thrust (``turn_thrust``:
  fins act only on a moving body) until the seabed rises ahead again; this sweeps the heading
  through the uphill direction, a gradient scan;
- **summit**: a full turn (360° by the compass) found no rising direction: the Explorer is on a
  local top, so it holds there for ``rest`` simulated seconds, then scans again.

Vertically it holds ``altitude`` metres above the seabed below it (proportional–derivative
control on depth, the derivative from successive pressures) but never shallower than
``min_depth``; with no echo below it descends slowly. It switches its emitter on (``emit``) and
keeps it on. ``sonar_ahead`` (beam 0) closer than ``obstacle`` metres forces a turn.

Parameters (defaults in brackets): ``altitude`` [3.0], ``thrust`` [0.7], ``turn_thrust``
[0.3], ``turn`` [0.8], ``slope_threshold`` [0.02], ``smoothing`` [0.3], ``rest`` [5.0],
``min_depth`` [1.0], ``kp`` [0.5], ``kd`` [2.0], ``obstacle`` [3.0], ``sonar_max_range``
[50.0], ``sonar_down`` [2], ``sonar_ahead_down`` [1], ``sonar_ahead`` [0], ``beam_elevations``
[[0, -45, -90, 0, 0] degrees], ``emit`` [true].
"""

from __future__ import annotations

import math
from typing import Any

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Reading, read_params
from shoal.agents.navigation import depth_from_pressure

DEFAULT_ELEVATIONS = (0.0, -45.0, -90.0, 0.0, 0.0)


class Explorer(Behaviour):
    """Hill-climbing seabed seeker with an emitter; see the module docstring."""

    PARAMS: dict[str, Any] = {
        "altitude": 3.0, "thrust": 0.7, "turn_thrust": 0.3, "turn": 0.8, "slope_threshold": 0.02,
        "smoothing": 0.3, "rest": 5.0, "min_depth": 1.0, "kp": 0.5, "kd": 2.0, "obstacle": 3.0,
        "sonar_max_range": 50.0, "sonar_down": 2, "sonar_ahead_down": 1, "sonar_ahead": 0,
        "emit": True}
    """Each param (beside ``beam_elevations``) with its default, as the module text lists."""
    accepts = (*PARAMS, "beam_elevations")

    def setup(self, info: AgentInfo) -> None:
        p = info.params
        read_params(self, p, self.PARAMS)
        elevations = p.get("beam_elevations", DEFAULT_ELEVATIONS)
        if not isinstance(elevations, (list, tuple)) or not all(
                isinstance(x, (int, float)) for x in elevations):
            raise ValueError("params.beam_elevations: expected a list of degrees per beam")
        self.elevations = [math.radians(float(x)) for x in elevations]
        self.dt = info.dt
        self.state = "climb"
        self.slope: float | None = None
        self.depth: float | None = None
        self.seabed_z: float | None = None
        self.turned = 0.0
        self.last_bearing: float | None = None
        self.rest_until = -math.inf

    # -- perception --------------------------------------------------------------------------
    def seabed_point(self, sonar: list[float], beam: int, pitch: float,
                     depth: float) -> tuple[float, float] | None:
        """``(ahead, z)`` of the seabed echo on ``beam``: metres ahead, height; None: no echo."""
        if beam >= len(sonar) or beam >= len(self.elevations):
            return None
        r = sonar[beam]
        if r is None or r >= self.sonar_max_range * 0.999:
            return None
        e = self.elevations[beam] + pitch
        return r * math.cos(e), -depth + r * math.sin(e)

    def observe(self, reading: Reading) -> tuple[float | None, float | None]:
        """Update depth, seabed height below and the smoothed slope; return (ddepth/dt, slope)."""
        pressure = reading.get("pressure")
        rate = None
        if pressure is not None:
            depth = depth_from_pressure(pressure)
            if self.depth is not None:
                rate = (depth - self.depth) / self.dt
            self.depth = depth
        if self.depth is None:
            return rate, None
        sonar = reading.get("sonar") or []
        pitch = math.radians(reading.get("compass_pitch", 0.0))
        below = self.seabed_point(sonar, self.sonar_down, pitch, self.depth)
        ahead = self.seabed_point(sonar, self.sonar_ahead_down, pitch, self.depth)
        self.seabed_z = None if below is None else below[1]
        if below is None or ahead is None or ahead[0] - below[0] < 0.1:
            return rate, None
        slope = (ahead[1] - below[1]) / (ahead[0] - below[0])
        self.slope = slope if self.slope is None else self.slope + self.smoothing * (
            slope - self.slope)
        return rate, self.slope

    # -- decision ----------------------------------------------------------------------------
    def act(self, reading: Reading) -> Action:
        rate, slope = self.observe(reading)
        return self.climb(reading, rate, slope)

    def climb(self, reading: Reading, rate: float | None, slope: float | None) -> Action:
        """The action of the climb / turn / summit machine for this reading's ``slope``."""
        sonar = reading.get("sonar") or []
        blocked = (self.sonar_ahead < len(sonar) and sonar[self.sonar_ahead] is not None
                   and sonar[self.sonar_ahead] < self.obstacle)
        forward, yaw = self.horizontal(reading.time, reading.get("compass"), slope, blocked)
        return Action(thrust=(forward, 0.0, self.vertical(rate)), fins=(yaw, 0.0),
                      emit=self.emit)

    def horizontal(self, time: float, bearing: float | None, slope: float | None,
                   blocked: bool) -> tuple[float, float]:
        """Forward thrust and yaw fin for the climb / turn / summit states."""
        if self.state == "summit":
            if time < self.rest_until:
                return 0.0, 0.0
            self.state, self.turned = "turn", 0.0
        if not blocked and slope is not None and slope > self.slope_threshold:
            self.state, self.turned = "climb", 0.0
            self.last_bearing = bearing
            return self.thrust, 0.0
        if self.state != "turn":
            self.state, self.turned = "turn", 0.0
        elif bearing is not None and self.last_bearing is not None:
            self.turned += abs((bearing - self.last_bearing + 180.0) % 360.0 - 180.0)
        self.last_bearing = bearing
        if self.turned >= 360.0 and not blocked:
            self.state = "summit"
            self.rest_until = time + self.rest
            return 0.0, 0.0
        return self.turn_thrust, self.turn

    def vertical(self, rate: float | None) -> float:
        """Up thrust holding ``altitude`` above the seabed (never above ``min_depth``)."""
        if self.depth is None:
            return 0.0
        if self.seabed_z is None:
            target = self.depth + 1.0  # no echo below: sink slowly towards the seabed
        else:
            target = max(self.min_depth, -self.seabed_z - self.altitude)
        error = self.depth - target  # > 0: too deep
        up = self.kp * error + self.kd * (rate or 0.0)
        return max(-1.0, min(1.0, up))

    def evaluate(self) -> dict[str, Any]:
        values: dict[str, Any] = {"state": self.state}
        if self.depth is not None:
            values["depth"] = self.depth
        if self.seabed_z is not None:
            values["seabed_z"] = self.seabed_z
        if self.slope is not None:
            values["slope"] = self.slope
        return values
