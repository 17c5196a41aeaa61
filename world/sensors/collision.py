"""Collision: an impact with the terrain during the last step, and the struck surface's normal.

``collision`` (bool; its dropout is a missed impact, which reads ``false``) and
``collision_normal`` (the struck triangle's upward unit normal in the body frame, ``[0, 0, 0]``
without an impact).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.frames import world_to_body
from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import SenseKey, Sensor


def collision(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    missed = model.sensors.noise["collision"].lost(b.agent_impact.shape[0], rng)
    impact = b.agent_impact & ~missed
    normal = world_to_body(b.agent_impact_normal, b.agent_heading, b.agent_pitch)
    normal[~impact] = 0.0
    return {"collision": impact, "collision_normal": normal}


def example(tick: int) -> dict[str, Any]:
    return {"collision": tick == 3,
            "collision_normal": [0.0, 0.0, 1.0] if tick == 3 else [0.0, 0.0, 0.0]}


SENSOR = Sensor(
    name="collision",
    keys=(SenseKey("collision", "bool|nil", "—", "the body hit the terrain during the last "
                   "step (a missed impact reads `false`, never nil)"),
          SenseKey("collision_normal", "[float; 3]|nil", "unit, body frame",
                   "the struck triangle's upward normal; `[0, 0, 0]` when `collision` is "
                   "false")),
    compute=collision,
    noise=NoiseSpec(dropout=0.001),  # an impact switch: a small chance to miss an impact
    noise_keys=("dropout",),
    example=example,
)
