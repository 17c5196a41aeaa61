"""Temperature (°C, in situ) from the water's thermocline profile at the body's depth."""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import SenseKey, Sensor


def temperature(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    z = state.bodies.agent_pos[:, 2]
    true = np.asarray(model.water.temperature_at(z), dtype=np.float64)
    return {"temperature": model.sensors.noise["temperature"].apply(true, rng)}


SENSOR = Sensor(
    name="temperature",
    keys=(SenseKey("temperature", "float|nil", "°C (in situ)",
                   "water temperature at the body's depth (thermocline profile)"),),
    compute=temperature,
    noise=NoiseSpec(sigma=0.005, resolution=0.001),  # CTD grade (SBE-like)
    example=lambda tick: {"temperature": 12.5},
    summary="°C (CTD grade)",
)
