"""Conductance (mS/cm) from the salinity and temperature profiles (``water.conductivity_at``).

When the scenario's dissolved field is salt (``[dissolved] species = "salt"``), the water at a
body carries that much more salt: its practical salinity rises by ΔS_P = (1000 c / ρ) ·
35 / 35.16504 (c kg/m³ of salt, ρ the water's density; the reference-composition ratio of
practical to absolute salinity), and the conductivity is TEOS-10's ``C_from_SP`` at the raised
salinity, the profile's temperature and the depth's pressure, for the bodies in salty water.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import at_bodies, one_key

PRACTICAL_PER_ABSOLUTE = 35.0 / 35.16504  # S_P / S_A of the reference composition


def conductivity(model: Any, state: Any, pos: np.ndarray) -> np.ndarray:
    """The profile's conductivity at the bodies' depths, raised where dissolved salt is."""
    true = np.asarray(model.water.conductivity_at(pos[:, 2]), dtype=np.float64)
    field = model.dissolved
    if field is not None and field.species == "salt" and state.dissolved is not None:
        true = _with_dissolved_salt(model, state, pos, true)
    return true


def _with_dissolved_salt(model: Any, state: Any, pos: np.ndarray, true: np.ndarray) -> np.ndarray:
    """``true`` with TEOS-10's conductivity where the dissolved field adds salt."""
    import gsw

    from shoal.world.dissolved import concentration_at

    salt = concentration_at(model.dissolved, state.dissolved, pos)
    hit = np.flatnonzero(salt > 0.0)
    if hit.size == 0:
        return true
    water, z = model.water, pos[hit, 2]
    extra = 1000.0 * salt[hit] / water.density_at(z) * PRACTICAL_PER_ABSOLUTE
    pressure = gsw.p_from_z(z, water.latitude)
    out = true.copy()
    out[hit] = gsw.C_from_SP(water.salinity_at(z) + extra, water.temperature_at(z), pressure)
    return out


SENSOR = one_key(
    "conductance", "float|nil", "mS/cm",
    "seawater conductivity (TEOS-10 `C_from_SP`) at the body's depth, with any dissolved salt "
    "(`[dissolved] species = \"salt\"`)",
    compute=at_bodies("conductance", conductivity, low=0.0),
    noise=NoiseSpec(sigma=0.005, resolution=0.001),
    example=41.2,
    summary="mS/cm",
)
