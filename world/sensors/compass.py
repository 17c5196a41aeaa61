"""Compass: the heading as a bearing (degrees clockwise from north) and the pitch (degrees).

Bearings wrap into ``[0, 360)`` after the noise, pitches are clipped to ``[-90, 90]`` (a
tilt-compensated compass reports the pitch too).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from shoal.world.sensors.frames import compass_bearing_deg
from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.sensor import SenseKey, Sensor


def compass(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b = state.bodies
    true = np.empty((b.agent_heading.shape[0], 2))
    true[:, 0] = compass_bearing_deg(b.agent_heading)
    np.degrees(b.agent_pitch, out=true[:, 1])
    measured = model.sensors.noise["compass"].apply(true, rng)
    bearing = np.empty(true.shape[0])
    pitch = np.empty(true.shape[0])
    _wrap_compass(measured, bearing, pitch)
    return {"compass": bearing, "compass_pitch": pitch}


@numba.njit(cache=True, nogil=True)
def _wrap_compass(measured, bearing, pitch):
    """Bearings into ``[0, 360)``, pitches into ``[-90, 90]`` (NaN, a lost reading, stays)."""
    for i in range(measured.shape[0]):
        h = measured[i, 0] % 360.0
        bearing[i] = 0.0 if h >= 360.0 else h  # a value just below 0 may round up to 360
        p = measured[i, 1]
        pitch[i] = -90.0 if p < -90.0 else (90.0 if p > 90.0 else p)


def warm_up() -> None:
    _wrap_compass(np.zeros((2, 2)), np.empty(2), np.empty(2))


def example(tick: int) -> dict[str, Any]:
    return {"compass": (90.0 - math.degrees(0.1 * tick)) % 360.0, "compass_pitch": 0.0}


SENSOR = Sensor(
    name="compass",
    keys=(SenseKey("compass", "float|nil", "degrees clockwise from north, `[0, 360)`",
                   "heading bearing"),
          SenseKey("compass_pitch", "float|nil", "degrees, nose-up positive, `[−90, 90]`",
                   "pitch (a tilt-compensated compass reports it)")),
    compute=compass,
    noise=NoiseSpec(sigma=1.0, resolution=0.1),  # magnetic compass
    warm_up=warm_up,
    example=example,
    summary="degrees (heading and pitch)",
)
