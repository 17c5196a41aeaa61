"""Proprioceptive sensors: flow, battery, accelerometer, compass and collision.

Each function is ``f(model, state, rng) -> {reading key: array over all N agents}``. Vector
readings are in the body frame (x forward, y left, z up; see ``frames``):

- ``flow`` (m/s): the water's velocity relative to the body, ``current(pos, t) - vel``;
- ``battery`` (fraction of capacity) and ``battery_j`` (J, the measured fraction × capacity);
- ``accelerometer`` (m/s²): the specific force ``acc - g`` with ``g = (0, 0, -gravity)``, what a
  real accelerometer measures (``[0, 0, +g]`` at rest and level); with
  ``[sensors.accelerometer] include_gravity = false`` the kinematic acceleration ``acc``;
- ``compass`` (degrees clockwise from north, ``[0, 360)``) and ``compass_pitch`` (degrees,
  nose up positive);
- ``collision`` (bool, an impact during the last step) and ``collision_normal`` (the struck
  surface's unit normal, ``[0, 0, 0]`` without an impact).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from shoal.world.sensors.frames import compass_bearing_deg, world_to_body


def flow(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    if model.features.currents:
        current = np.asarray(model.water.current_at(b.agent_pos, state.time), dtype=np.float64)
    else:
        current = np.zeros_like(b.agent_pos)
    relative = world_to_body(current - b.agent_vel, b.agent_heading, b.agent_pitch)
    return {"flow": model.sensors.noise["flow"].apply(relative, rng)}


def battery(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    capacity = model.bodies.agent_battery_capacity
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(capacity > 0, state.bodies.agent_battery / capacity, 0.0)
    measured = model.sensors.noise["battery"].apply(fraction, rng, low=0.0, high=1.0)
    return {"battery": measured, "battery_j": measured * capacity}


def accelerometer(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    acc = np.array(b.agent_acc, dtype=np.float64)
    if model.sensors.include_gravity:
        acc[:, 2] += model.gravity
    body = world_to_body(acc, b.agent_heading, b.agent_pitch)
    return {"accelerometer": model.sensors.noise["accelerometer"].apply(body, rng)}


def compass(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    true = np.empty((b.agent_heading.shape[0], 2))
    true[:, 0] = compass_bearing_deg(b.agent_heading)
    np.degrees(b.agent_pitch, out=true[:, 1])
    measured = model.sensors.noise["compass"].apply(true, rng)
    bearing = np.empty(true.shape[0])
    pitch = np.empty(true.shape[0])
    _wrap_compass(measured, bearing, pitch)
    return {"compass": bearing, "compass_pitch": pitch}


@numba.njit(cache=True, nogil=True)
def _wrap_compass(measured, bearing, pitch):
    """Bearings into ``[0, 360)``, pitches into ``[-90, 90]`` (NaN, a lost reading, stays)."""
    for i in range(measured.shape[0]):
        h = measured[i, 0] % 360.0
        bearing[i] = 0.0 if h >= 360.0 else h  # a value just below 0 may round up to 360
        p = measured[i, 1]
        pitch[i] = -90.0 if p < -90.0 else (90.0 if p > 90.0 else p)


def collision(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    missed = model.sensors.noise["collision"].lost(b.agent_impact.shape[0], rng)
    impact = b.agent_impact & ~missed
    normal = world_to_body(b.agent_impact_normal, b.agent_heading, b.agent_pitch)
    normal[~impact] = 0.0
    return {"collision": impact, "collision_normal": normal}
