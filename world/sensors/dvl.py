"""Doppler velocity log (m/s, body frame): the body's velocity over the seabed.

A DVL's acoustic beams lock on the bottom and measure the body's velocity over ground (here
``agent_vel`` in the body frame). With the ``flow`` sensor (the water relative to the body) it
gives the current itself, ``flow + dvl``: how real plume-tracing AUVs tell up-current from
down-current. The bottom lock is lost, and the reading is ``nil``, more than ``max_altitude``
above the seabed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.frames import world_to_body
from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import one_key, one_option


def dvl(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    over_ground = world_to_body(b.agent_vel, b.agent_heading, b.agent_pitch)
    measured = model.sensors.noise["dvl"].apply(over_ground, rng)
    altitude = b.agent_pos[:, 2] - model.terrain.height_at(b.agent_pos[:, :2])
    measured[altitude > model.sensors.options["dvl"]["max_altitude"]] = np.nan
    return {"dvl": measured}


SENSOR = one_key(
    "dvl", "[float; 3]|nil", "m/s, body frame",
    "the body's velocity over the seabed (bottom lock; nil beyond `max_altitude`)",
    compute=dvl,
    noise=NoiseSpec(sigma=0.005, resolution=0.001),
    **one_option("max_altitude", 100.0, low=0.0, strict_low=True),
    example=[0.8, 0.0, 0.0],
    summary="m/s per axis over ground",
)
