"""A turbidity sensor (NTU): the water clouds towards the seabed, where sediment is stirred up.

    turbidity = background + near_bed * exp(-altitude / scale)

with the altitude above the seabed under the body, measured with the sensor's noise.
"""

from dataclasses import dataclass

import numpy as np

from shoal.world.sensors import NoiseSpec, SenseKey, Sensor, read_float


@dataclass(frozen=True)
class Turbidity:
    background: float  # NTU, high in the column
    near_bed: float  # NTU added at the seabed
    scale: float  # m, how fast the cloud thins with altitude


def parse(table, where):
    return Turbidity(
        background=read_float(table, "background", 0.5, where=where, low=0.0),
        near_bed=read_float(table, "near_bed", 20.0, where=where, low=0.0),
        scale=read_float(table, "scale", 2.0, where=where, low=0.0, strict_low=True))


def turbidity(model, state, rng):
    cloud = model.sensors.options["turbidity"]
    pos = state.bodies.agent_pos
    altitude = np.maximum(pos[:, 2] - model.terrain.height_at(pos[:, :2]), 0.0)
    true = cloud.background + cloud.near_bed * np.exp(-altitude / cloud.scale)
    return {"turbidity": model.sensors.noise["turbidity"].apply(true, rng, low=0.0)}


SENSOR = Sensor(
    name="turbidity",
    keys=(SenseKey("turbidity", "float|nil", "NTU", "suspended sediment around the body"),),
    compute=turbidity,
    noise=NoiseSpec(sigma=0.1, resolution=0.01),
    option_keys=("background", "near_bed", "scale"),
    parse=parse,
)
