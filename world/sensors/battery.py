"""Battery: the state of charge as a fraction of capacity and in joules.

``battery`` is ``agent_battery`` over the kind's capacity (the noise applies to it);
``battery_j`` is the measured fraction × capacity, the same measurement in joules.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import SenseKey, Sensor


def battery(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    capacity = model.bodies.agent_battery_capacity
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(capacity > 0, state.bodies.agent_battery / capacity, 0.0)
    measured = model.sensors.noise["battery"].apply(fraction, rng, low=0.0, high=1.0)
    return {"battery": measured, "battery_j": measured * capacity}


SENSOR = Sensor(
    name="battery",
    keys=(SenseKey("battery", "float|nil", "fraction 0..1", "state of charge (noise applies "
                   "here)"),
          SenseKey("battery_j", "float|nil", "J", "`battery × capacity` (the same measurement "
                   "in joules)")),
    compute=battery,
    noise=NoiseSpec(sigma=0.002, resolution=0.001),
    example=lambda tick: {"battery": 0.99, "battery_j": 356400.0},
    summary="fraction",
)
