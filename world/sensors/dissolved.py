"""Dissolved contaminant (mg/L): the ``[dissolved]`` field's concentration at the body.

Trilinear over the water cells around the body's centre
(:func:`shoal.world.dissolved.concentration_at`); 0 when the scenario has no ``[dissolved]``
table or ``[features] dissolved = false``. The field holds kg/m³; 1 kg/m³ is 1000 mg/L.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import SenseKey, Sensor

MG_PER_L = 1000.0  # mg/L per kg/m³


def dissolved(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    pos = state.bodies.agent_pos
    true = np.zeros(pos.shape[0])
    if model.dissolved is not None and state.dissolved is not None:
        from shoal.world.dissolved import concentration_at

        true = MG_PER_L * concentration_at(model.dissolved, state.dissolved, pos)
    return {"dissolved": model.sensors.noise["dissolved"].apply(true, rng, low=0.0)}


SENSOR = Sensor(
    name="dissolved",
    keys=(SenseKey("dissolved", "float|nil", "mg/L",
                   "the dissolved contaminant's concentration at the body (`[dissolved]`)"),),
    compute=dissolved,
    # a fluorometer for dissolved hydrocarbons resolves ~1 µg/L
    noise=NoiseSpec(sigma=0.002, resolution=0.001),
    example=lambda tick: {"dissolved": 0.05},
    summary="mg/L",
)
