"""Slick (m): the surface slick's thickness over bodies whose top is near the surface.

Reads ``slick_thickness_at`` for bodies whose top (``z + radius``) is within
``[sensors.slick] depth`` of the surface; exactly 0 elsewhere or with ``[features] slick =
false``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec, read_float
from shoal.world.sensors.sensor import SenseKey, Sensor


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


def parse(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    return {"slick_depth": read_float(table, "depth", 0.5, where=where, low=0.0)}


SENSOR = Sensor(
    name="slick",
    keys=(SenseKey("slick", "float|nil", "m",
                   "surface slick thickness above the body; exactly `0.0` unless the body's "
                   "top is within `depth` of the surface"),),
    compute=slick,
    noise=NoiseSpec(sigma=1e-6, resolution=1e-7),  # ~1 µm repeatability of a film gauge
    option_keys=("depth",),
    parse=parse,
    model_fields=True,
    example=lambda tick: {"slick": 0.0},
    summary="m",
)
