"""Gravity and buoyancy: the net vertical force on each body.

``F_z = (rho(z) * V - m) * g`` newtons, with ``rho(z)`` the in-situ sea-water density at the
body's centre (``WaterModel.density_at``, TEOS-10), ``V`` the displaced volume and ``m`` the
mass. A body with ``rho V > m`` (positively buoyant) rises when nothing pushes it down.
"""

from __future__ import annotations

import numpy as np


def net_buoyancy(mass: np.ndarray, volume: np.ndarray, density: np.ndarray, g: float) -> np.ndarray:
    """Upward force ``(N,)`` N: buoyancy ``rho V g`` minus weight ``m g``."""
    return (density * volume - mass) * g
