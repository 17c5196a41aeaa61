"""The paper's Supporter (DISCOVERY §3): keep a specified range from the Explorer.

Each tick the Supporter looks for the Explorer's signal (``signal_id``, ``signal_dir`` in the
body frame, ``signal_strength`` in dB) and estimates its distance from the strength alone, by
inverting the received-level law of docs/sensors.md (``source_level``, ``spreading`` and
``absorption`` params; an exponential moving average, weight ``smoothing``, damps the level's
noise). With ``r`` the specified ``range`` and ``tol`` the ``tolerance``:

- (i) farther than ``r + tol``: thrust along the sensed direction of the Explorer;
- (ii) closer than ``r - tol``: thrust away from it;
- within ``r ± tol``: hold (no thrust), or with ``variant = "sphere"`` (rule iii, "sphere
  tracing") move orthogonally to the Explorer's direction, along a tangent that wanders slowly
  at random (a per-agent stream seeded by ``seed`` and the agent id), so the Supporters spread
  over the sphere of radius ``r``;
- signal lost: treat the last sensed direction as valid (kept in the world frame, turned back
  into the body frame with the compass) and follow it, with ``extra_thrust_level`` instead of
  ``thrust`` when ``extra_thrust = true`` (the "extra-thrust behaviour"). Before any signal has
  been sensed the Supporter holds.

It also keeps ``min_altitude`` metres off the seabed (the down-looking sonar beam,
``sonar_down``) and stays below the surface (``min_depth``).

Parameters (scenario ``[[agents]] params``; defaults in brackets): ``range`` [10.0],
``tolerance`` [1.0], ``variant`` ["basic" | "sphere"], ``extra_thrust`` [false], ``thrust``
[0.6], ``extra_thrust_level`` [1.0], ``target`` [-1: the strongest emitter, else an id],
``source_level`` [170.0], ``spreading`` [20.0], ``absorption`` [1.0], ``smoothing`` [0.3],
``wander`` [0.05 rad per tick], ``min_altitude`` [1.5], ``min_depth`` [0.5], ``sonar_down``
[2], ``seed`` [0].
"""

from __future__ import annotations

import math
from typing import Any

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Reading, read_params
from shoal.agents.navigation import (
    RANGING_PARAMS,
    Vec,
    body_to_world,
    cross,
    depth_from_pressure,
    heading_from_compass,
    range_from_level,
    reject,
    scale,
    unit,
    world_to_body,
)
from shoal.rng import stream

VARIANTS = ("basic", "sphere")


class Supporter(Behaviour):
    """Rules (i)-(iii) of §3 with the extra-thrust variant; see the module docstring."""

    PARAMS: dict[str, Any] = {
        "range": 10.0, "tolerance": 1.0, "variant": "basic", "extra_thrust": False,
        "thrust": 0.6, "extra_thrust_level": 1.0, "target": -1, **RANGING_PARAMS,
        "smoothing": 0.3, "wander": 0.05, "min_altitude": 1.5, "min_depth": 0.5,
        "sonar_down": 2, "seed": 0}
    """Each param with its default, as the module text lists."""
    accepts = tuple(PARAMS)

    def setup(self, info: AgentInfo) -> None:
        read_params(self, info.params, self.PARAMS)
        if self.variant not in VARIANTS:
            raise ValueError(f"params.variant: expected one of {', '.join(VARIANTS)}, "
                             f"got {self.variant!r}")
        for name in ("range", "thrust", "extra_thrust_level", "smoothing"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"params.{name}: expected a positive number")
        self.rng = stream(self.seed, "supporter", info.id)
        self.heading = info.heading
        self.pitch = 0.0
        self.last_dir_world: Vec | None = None
        self.estimate: float | None = None
        self.tangent_world: Vec = unit(tuple(self.rng.normal(size=3)))  # type: ignore[arg-type]
        self.state = "searching"

    # -- perception --------------------------------------------------------------------------
    def sense_explorer(self, reading: Reading) -> tuple[Vec, float] | None:
        """The Explorer's body-frame direction and its level in dB, or None if not sensed."""
        ids = reading.get("signal_id")
        if not ids:
            return None
        strengths = reading["signal_strength"]
        if self.target >= 0:
            if self.target not in ids:
                return None
            k = ids.index(self.target)
        else:
            k = max(range(len(ids)), key=strengths.__getitem__)
        return tuple(reading["signal_dir"][k]), float(strengths[k])  # type: ignore[return-value]

    def estimate_range(self, level_db: float) -> float:
        d = range_from_level(level_db, self.source_level, self.spreading, self.absorption)
        if self.estimate is None:
            self.estimate = d
        else:
            self.estimate += self.smoothing * (d - self.estimate)
        return self.estimate

    # -- decision ----------------------------------------------------------------------------
    def act(self, reading: Reading) -> Action:
        bearing = reading.get("compass")
        if bearing is not None:
            self.heading = heading_from_compass(bearing)
        self.pitch = math.radians(reading.get("compass_pitch", 0.0))
        sensed = self.sense_explorer(reading)
        if sensed is not None:
            direction, level = sensed
            direction = unit(direction)
            self.last_dir_world = body_to_world(direction, self.heading, self.pitch)
            thrust = self.rule(direction, self.estimate_range(level))
        elif self.last_dir_world is not None:
            self.state = "lost"
            direction = world_to_body(self.last_dir_world, self.heading, self.pitch)
            level = self.extra_thrust_level if self.extra_thrust else self.thrust
            thrust = scale(direction, level)
        else:
            self.state = "searching"
            thrust = (0.0, 0.0, 0.0)
        return Action(thrust=self.keep_clear(reading, thrust))

    def rule(self, direction: Vec, distance: float) -> Vec:
        """Rules (i)-(iii) for a unit body-frame ``direction`` at an estimated ``distance``."""
        error = distance - self.range
        if error > self.tolerance:
            self.state = "approach"
            return scale(direction, self.thrust)
        if error < -self.tolerance:
            self.state = "retreat"
            return scale(direction, -self.thrust)
        if self.variant == "sphere":
            self.state = "orbit"
            return scale(self.orbit_direction(direction), self.thrust)
        self.state = "hold"
        return (0.0, 0.0, 0.0)

    def orbit_direction(self, direction: Vec) -> Vec:
        """A unit body-frame vector orthogonal to ``direction`` (the wandering tangent)."""
        jitter = self.rng.normal(scale=self.wander, size=3)
        t = self.tangent_world
        self.tangent_world = unit((t[0] + jitter[0], t[1] + jitter[1], t[2] + jitter[2]))
        tangent = reject(world_to_body(self.tangent_world, self.heading, self.pitch), direction)
        if max(abs(x) for x in tangent) < 1e-9:
            tangent = cross(direction, (0.0, 0.0, 1.0))
            if max(abs(x) for x in tangent) < 1e-9:
                tangent = cross(direction, (0.0, 1.0, 0.0))
        return unit(tangent)

    def keep_clear(self, reading: Reading, thrust: Vec) -> Vec:
        """Add upward thrust near the seabed and downward thrust at the surface."""
        tx, ty, tz = thrust
        sonar = reading.get("sonar")
        if sonar and len(sonar) > self.sonar_down and sonar[self.sonar_down] < self.min_altitude:
            tz = max(tz, self.thrust)
        pressure = reading.get("pressure")
        if pressure is not None and depth_from_pressure(pressure) < self.min_depth:
            tz = min(tz, -self.thrust)
        return (tx, ty, tz)

    def evaluate(self) -> dict[str, Any]:
        values: dict[str, Any] = {"state": self.state, "range": self.range}
        if self.estimate is not None:
            values["range_estimate"] = self.estimate
        return values
