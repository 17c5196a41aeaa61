"""Dissolved contaminant (mg/L): the ``[dissolved]`` field's concentration at the body.

Trilinear over the water cells around the body's centre
(:func:`shoal.world.dissolved.concentration_at`); 0 when the scenario has no ``[dissolved]``
table or ``[features] dissolved = false``. The field holds kg/m³; 1 kg/m³ is 1000 mg/L.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import at_bodies, one_key

MG_PER_L = 1000.0  # mg/L per kg/m³


def concentration(model: Any, state: Any, pos: np.ndarray) -> np.ndarray | None:
    """mg/L of the dissolved field at each body's centre (None without one)."""
    if model.dissolved is None or state.dissolved is None:
        return None
    from shoal.world.dissolved import concentration_at

    return MG_PER_L * concentration_at(model.dissolved, state.dissolved, pos)


SENSOR = one_key(
    "dissolved", "float|nil", "mg/L",
    "the dissolved contaminant's concentration at the body (`[dissolved]`)",
    compute=at_bodies("dissolved", concentration, low=0.0),
    # a fluorometer for dissolved hydrocarbons resolves ~1 µg/L
    noise=NoiseSpec(sigma=0.002, resolution=0.001),
    example=0.05,
    summary="mg/L",
)
