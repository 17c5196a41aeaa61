"""Chemical (droplets per m³): oil droplets within ``[sensors.chemical] radius`` of the body.

Counts the active droplets within the sampling sphere around the body's centre over the sphere's
volume (``shoal.world.contaminants.droplet_concentration_at``, a k-d tree query); 0 when
``[features] contaminants = false``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec, read_float
from shoal.world.sensors.sensor import SenseKey, Sensor


def chemical(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    pos = state.bodies.agent_pos
    if model.features.contaminants:
        from shoal.world.contaminants import droplet_concentration_at

        true = np.asarray(droplet_concentration_at(
            model.contaminants, state.particles, pos, model.sensors.chemical_radius),
            dtype=np.float64)
    else:
        true = np.zeros(pos.shape[0])
    return {"chemical": model.sensors.noise["chemical"].apply(true, rng, low=0.0)}


def parse(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    return {"chemical_radius": read_float(table, "radius", 1.0, where=where, low=0.0,
                                          strict_low=True)}


SENSOR = Sensor(
    name="chemical",
    keys=(SenseKey("chemical", "float|nil", "droplets per m³",
                   "oil droplets within `radius` of the body's centre, over the sphere's "
                   "volume"),),
    compute=chemical,
    # optical/fluorometric oil sensor; one droplet in the default 1 m sphere is 0.24 per m³
    noise=NoiseSpec(sigma=0.05, resolution=0.001),
    option_keys=("radius",),
    parse=parse,
    model_fields=True,
    example=lambda tick: {"chemical": 0.25},
    summary="droplets/m³ (one droplet in the 1 m sphere is 0.24)",
)
