"""Slick (m): the surface slick's thickness over bodies whose top is near the surface.

Reads ``slick_thickness_at`` for bodies whose top (``z + radius``) is within
``[sensors.slick] depth`` of the surface; exactly 0 elsewhere or with ``[features] slick =
false``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import one_key, one_option


def slick(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    pos = state.bodies.agent_pos
    true = np.zeros(pos.shape[0])
    surfaced = pos[:, 2] + model.bodies.agent_radius >= -model.sensors.slick_depth
    if model.features.slick and surfaced.any():
        from shoal.world.slick import slick_thickness_at

        true[surfaced] = slick_thickness_at(model.slick, state.slick, pos[surfaced, :2])
    measured = model.sensors.noise["slick"].apply(true, rng, low=0.0)
    measured[~surfaced] = 0.0  # below the surface the gauge sees no film at all
    return {"slick": measured}


SENSOR = one_key(
    "slick", "float|nil", "m",
    "surface slick thickness above the body; exactly `0.0` unless the body's top is within "
    "`depth` of the surface",
    compute=slick,
    noise=NoiseSpec(sigma=1e-6, resolution=1e-7),  # ~1 µm repeatability of a film gauge
    **one_option("depth", 0.5, field="slick_depth", low=0.0),
    model_fields=True,
    example=0.0,
    summary="m",
)
