"""Conductance (mS/cm) from the salinity and temperature profiles (``water.conductivity_at``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import SenseKey, Sensor


def conductance(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    z = state.bodies.agent_pos[:, 2]
    true = np.asarray(model.water.conductivity_at(z), dtype=np.float64)
    return {"conductance": model.sensors.noise["conductance"].apply(true, rng, low=0.0)}


SENSOR = Sensor(
    name="conductance",
    keys=(SenseKey("conductance", "float|nil", "mS/cm",
                   "seawater conductivity (TEOS-10 `C_from_SP`) at the body's depth"),),
    compute=conductance,
    noise=NoiseSpec(sigma=0.005, resolution=0.001),
    example=lambda tick: {"conductance": 41.2},
    summary="mS/cm",
)
