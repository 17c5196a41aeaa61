"""Temperature (°C, in situ) from the water's thermocline profile at the body's depth."""

from __future__ import annotations

from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import at_bodies, depth_profile, one_key

SENSOR = one_key(
    "temperature", "float|nil", "°C (in situ)",
    "water temperature at the body's depth (thermocline profile)",
    compute=at_bodies("temperature", depth_profile("temperature_at")),
    noise=NoiseSpec(sigma=0.005, resolution=0.001),  # CTD grade (SBE-like)
    example=12.5,
    summary="°C (CTD grade)",
)
