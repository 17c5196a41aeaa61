"""Flow (m/s, body frame): the water's velocity relative to the body, ``current(pos, t) - vel``.

The current is ``water.current_at`` (zero with ``[features] currents = false``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.frames import world_to_body
from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import one_key


def flow(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    if model.features.currents:
        current = np.asarray(model.water.current_at(b.agent_pos, state.time), dtype=np.float64)
    else:
        current = np.zeros_like(b.agent_pos)
    relative = world_to_body(current - b.agent_vel, b.agent_heading, b.agent_pitch)
    return {"flow": model.sensors.noise["flow"].apply(relative, rng)}


SENSOR = one_key(
    "flow", "[float; 3]|nil", "m/s, body frame",
    "water velocity relative to the body: `current(pos, t) − body velocity`",
    compute=flow,
    noise=NoiseSpec(sigma=0.01, resolution=0.001),  # DVL/ADCP-like
    example=[-0.1, 0.05, 0.0],
    summary="m/s per axis (DVL/ADCP-like)",
)
