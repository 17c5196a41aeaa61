"""A tender: a vehicle that visits beacon nodes in turn and docks with each to recharge it.

The tender homes on the beacons' signals (``signal_id``, ``signal_dir``, ``signal_strength``)
and estimates each one's distance from its strength, like the Supporter
(:func:`shoal.agents.navigation.range_from_level`). It keeps a tour of the beacon ids it has sensed
(ascending), starts at the one its own id picks (``id mod len(tour)``, so several tenders spread
out) and works on one at a time:

- **approach**: thrust along the target's direction (``thrust``) until the estimated distance
  is within ``dock_distance`` metres (centre to centre; the world docks when the surface gap is
  within the kind's ``dock_range``);
- **dock**: send ``dock = <target>`` every tick for ``dock_time`` simulated seconds while
  holding station (a small proportional thrust towards ``hold_distance``), then move on to the
  next beacon of the tour;
- target not sensed: follow its last sensed direction (kept in the world frame via the compass);
  nothing sensed yet: hold.

It stops giving energy when its own battery falls below ``reserve`` (fraction), and keeps
``min_altitude`` metres off the seabed. Parameters (defaults): ``thrust`` [0.6],
``dock_distance`` [1.5], ``hold_distance`` [1.0], ``dock_time`` [10.0], ``reserve`` [0.2],
``source_level`` [170.0], ``spreading`` [20.0], ``absorption`` [1.0], ``smoothing`` [0.3],
``min_altitude`` [1.0], ``sonar_down`` [2].
"""

from __future__ import annotations

import math
from typing import Any

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Reading, read_params
from shoal.agents.navigation import (
    RANGING_PARAMS,
    Vec,
    body_to_world,
    heading_from_compass,
    range_from_level,
    scale,
    unit,
    world_to_body,
)


class Tender(Behaviour):
    """Tour the beacons, docking with each; see the module docstring."""

    PARAMS: dict[str, Any] = {
        "thrust": 0.6, "dock_distance": 1.5, "hold_distance": 1.0, "dock_time": 10.0,
        "reserve": 0.2, **RANGING_PARAMS, "smoothing": 0.3, "min_altitude": 1.0, "sonar_down": 2}
    """Each param with its default, as the module text lists."""
    accepts = tuple(PARAMS)

    def setup(self, info: AgentInfo) -> None:
        read_params(self, info.params, self.PARAMS)
        self.heading = info.heading
        self.tour: list[int] = []
        self.target: int | None = None
        self.estimates: dict[int, float] = {}
        self.last_dir_world: Vec | None = None
        self.dock_until: float | None = None
        self.docks = 0
        self.state = "searching"

    def observe(self, reading: Reading) -> dict[int, tuple[Vec, float]]:
        """Sensed beacons: id -> (unit body-frame direction, smoothed distance estimate)."""
        ids = reading.get("signal_id") or []
        seen = {}
        for k, beacon in enumerate(ids):
            d = range_from_level(reading["signal_strength"][k], self.source_level,
                                 self.spreading, self.absorption)
            old = self.estimates.get(beacon)
            d = d if old is None else old + self.smoothing * (d - old)
            self.estimates[beacon] = d
            seen[beacon] = (unit(tuple(reading["signal_dir"][k])), d)  # type: ignore[arg-type]
            if beacon not in self.tour:
                self.tour.append(beacon)
                self.tour.sort()
        return seen

    def next_target(self) -> None:
        if not self.tour:
            self.target = None
            return
        if self.target is None:  # tenders start at different beacons (by id), then go round
            self.target = self.tour[self.info.id % len(self.tour)]
            return
        later = [b for b in self.tour if b > self.target]
        self.target = later[0] if later else self.tour[0]

    def act(self, reading: Reading) -> Action:
        bearing = reading.get("compass")
        if bearing is not None:
            self.heading = heading_from_compass(bearing)
        pitch = math.radians(reading.get("compass_pitch", 0.0))
        seen = self.observe(reading)
        if self.target is None:
            self.next_target()
        dock = -1
        if self.target is not None and self.target in seen:
            direction, distance = seen[self.target]
            self.last_dir_world = body_to_world(direction, self.heading, pitch)
            thrust, dock = self.work(reading, direction, distance)
        elif self.last_dir_world is not None:
            self.state = "lost"
            thrust = scale(world_to_body(self.last_dir_world, self.heading, pitch), self.thrust)
        else:
            self.state = "searching"
            thrust = (0.0, 0.0, 0.0)
        return Action(thrust=self.keep_clear(reading, thrust), dock=dock)

    def work(self, reading: Reading, direction: Vec, distance: float) -> tuple[Vec, int]:
        """Approach or dock with the current target; returns (thrust, dock id or -1)."""
        if self.dock_until is None and distance > self.dock_distance:
            self.state = "approach"
            return scale(direction, self.thrust), -1
        if self.dock_until is None:
            self.dock_until = reading.time + self.dock_time
            self.docks += 1
        hold = max(-0.3, min(0.3, 0.5 * (distance - self.hold_distance)))
        battery = reading.get("battery")
        giving = battery is None or battery > self.reserve
        if reading.time >= self.dock_until:
            self.dock_until = None
            self.next_target()
            self.state = "approach"
            return scale(direction, hold), -1
        self.state = "docking" if giving else "reserve"
        return scale(direction, hold), (self.target if giving else -1)  # type: ignore[return-value]

    def keep_clear(self, reading: Reading, thrust: Vec) -> Vec:
        sonar = reading.get("sonar")
        if sonar and len(sonar) > self.sonar_down and sonar[self.sonar_down] < self.min_altitude:
            return (thrust[0], thrust[1], max(thrust[2], self.thrust))
        return thrust

    def evaluate(self) -> dict[str, Any]:
        values: dict[str, Any] = {"state": self.state, "docks": self.docks}
        if self.target is not None:
            values["target"] = self.target
            if self.target in self.estimates:
                values["target_distance"] = self.estimates[self.target]
        return values
