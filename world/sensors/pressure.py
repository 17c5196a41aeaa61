"""Pressure (dbar, sea pressure) from the body's depth by TEOS-10 (``water.pressure_dbar_at``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import SenseKey, Sensor


def pressure(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    z = state.bodies.agent_pos[:, 2]
    true = np.asarray(model.water.pressure_dbar_at(z), dtype=np.float64)
    return {"pressure": model.sensors.noise["pressure"].apply(true, rng, low=0.0)}


SENSOR = Sensor(
    name="pressure",
    keys=(SenseKey("pressure", "float|nil", "dbar (sea pressure, 0 at the surface)",
                   "TEOS-10 `p_from_z` at the body's depth and the water's latitude"),),
    compute=pressure,
    noise=NoiseSpec(sigma=0.02, resolution=0.01),
    example=lambda tick: {"pressure": 15.1 + 0.01 * tick},
    summary="dbar",
)
