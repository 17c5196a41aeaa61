"""Accelerometer (m/s², body frame): the specific force a real accelerometer measures.

``acc - g`` with ``g = (0, 0, -gravity)``, so ``[0, 0, +g]`` at rest and level; with
``[sensors.accelerometer] include_gravity = false`` the kinematic acceleration ``acc``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.frames import world_to_body
from shoal.world.sensors.noise import NoiseSpec, read_bool
from shoal.world.sensors.sensor import one_key, one_option


def accelerometer(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    acc = np.array(b.agent_acc, dtype=np.float64)
    if model.sensors.include_gravity:
        acc[:, 2] += model.gravity
    body = world_to_body(acc, b.agent_heading, b.agent_pitch)
    return {"accelerometer": model.sensors.noise["accelerometer"].apply(body, rng)}


SENSOR = one_key(
    "accelerometer", "[float; 3]|nil", "m/s², body frame",
    "specific force: last step's acceleration minus gravity, so `[0, 0, +g]` at rest and level, "
    "`[g sin p, 0, g cos p]` at rest pitched by p; with `include_gravity = false`, the "
    "kinematic acceleration",
    compute=accelerometer,
    noise=NoiseSpec(sigma=0.02, resolution=0.001),  # MEMS, ~2 mg
    **one_option("include_gravity", True, read=read_bool),
    model_fields=True,
    example=[0.0, 0.0, 9.81],
    summary="m/s² per axis (MEMS, ~2 mg)",
)
