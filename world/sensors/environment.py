"""Environmental sensors: the water column (CTD) and the contaminants around each body.

Each function is ``f(model, state, rng) -> {reading key: array over all N agents}`` and reads
ground truth from the water, contaminant and slick models at every agent's position at once:

- ``temperature`` (°C) from the water's thermocline profile at the body's depth;
- ``pressure`` (dbar, sea pressure) from depth by TEOS-10 (``water.pressure_dbar_at``);
- ``conductance`` (mS/cm) from the salinity and temperature profiles (``water.conductivity_at``);
- ``chemical`` (droplets per m³) within ``[sensors.chemical] radius`` of the body's centre;
- ``slick`` (m) thickness of the surface slick over bodies whose top is within
  ``[sensors.slick] depth`` of the surface, 0 elsewhere.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def temperature(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    z = state.bodies.agent_pos[:, 2]
    true = np.asarray(model.water.temperature_at(z), dtype=np.float64)
    return {"temperature": model.sensors.noise["temperature"].apply(true, rng)}


def pressure(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    z = state.bodies.agent_pos[:, 2]
    true = np.asarray(model.water.pressure_dbar_at(z), dtype=np.float64)
    return {"pressure": model.sensors.noise["pressure"].apply(true, rng, low=0.0)}


def conductance(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    z = state.bodies.agent_pos[:, 2]
    true = np.asarray(model.water.conductivity_at(z), dtype=np.float64)
    return {"conductance": model.sensors.noise["conductance"].apply(true, rng, low=0.0)}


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
