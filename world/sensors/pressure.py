"""Pressure (dbar, sea pressure) from the body's depth by TEOS-10 (``water.pressure_dbar_at``)."""

from __future__ import annotations

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import at_bodies, depth_profile, one_key

SENSOR = one_key(
    "pressure", "float|nil", "dbar (sea pressure, 0 at the surface)",
    "TEOS-10 `p_from_z` at the body's depth and the water's latitude",
    compute=at_bodies("pressure", depth_profile("pressure_dbar_at"), low=0.0),
    noise=NoiseSpec(sigma=0.02, resolution=0.01),
    example=lambda tick: 15.1 + 0.01 * tick,
    summary="dbar",
)
