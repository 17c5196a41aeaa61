"""Chemical (droplets per m³): oil droplets within ``[sensors.chemical] radius`` of the body.

Counts the active droplets within the sampling sphere around the body's centre over the sphere's
volume (``shoal.world.contaminants.droplet_concentration_at``, a k-d tree query); 0 when
``[features] contaminants = false``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import at_bodies, one_key, one_option


def droplets(model: Any, state: Any, pos: np.ndarray) -> np.ndarray | None:
    """Droplets per m³ in each body's sampling sphere (None without contaminants)."""
    if not model.features.contaminants:
        return None
    from shoal.world.contaminants import droplet_concentration_at

    return droplet_concentration_at(model.contaminants, state.particles, pos,
                                    model.sensors.chemical_radius)


SENSOR = one_key(
    "chemical", "float|nil", "droplets per m³",
    "oil droplets within `radius` of the body's centre, over the sphere's volume",
    compute=at_bodies("chemical", droplets, low=0.0),
    # optical/fluorometric oil sensor; one droplet in the default 1 m sphere is 0.24 per m³
    noise=NoiseSpec(sigma=0.05, resolution=0.001),
    **one_option("radius", 1.0, field="chemical_radius", low=0.0, strict_low=True),
    model_fields=True,
    example=0.25,
    summary="droplets/m³ (one droplet in the 1 m sphere is 0.24)",
)
