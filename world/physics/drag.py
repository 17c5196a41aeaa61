"""Quadratic hydrodynamic drag relative to the water.

``F_d = -1/2 rho C_d A |u| u`` with ``u = v - w`` the body's velocity relative to the water
current ``w``. The integrator treats drag linearly implicitly: with the drag rate
``c = rho * (C_d A / 2) * |u_n| / m`` (1/s) frozen at the start of the step,
``v_{n+1} = (v_n + dt a + dt c w) / (1 + dt c)``. That update is unconditionally stable (small,
light bodies at high speed would make explicit drag blow up) and its fixed point is exactly the
terminal velocity ``a = c (v - w)``, i.e. ``m a = 1/2 rho C_d A |u| u``.
"""

from __future__ import annotations

import numpy as np


def drag_force(density: np.ndarray, drag_factor: np.ndarray, rel_vel: np.ndarray) -> np.ndarray:
    """Drag ``(N, 3)`` N on bodies moving at ``rel_vel (N, 3)`` through the water.

    ``drag_factor`` is ``C_d A / 2`` (m²) per body.
    """
    speed = np.sqrt(np.einsum("ij,ij->i", rel_vel, rel_vel))
    return -(density * drag_factor * speed)[:, None] * rel_vel


def drag_rate(
    density: np.ndarray, drag_factor: np.ndarray, inv_mass: np.ndarray, rel_speed: np.ndarray
) -> np.ndarray:
    """The linearised drag rate ``c = rho (C_d A / 2) |u| / m`` ``(N,)`` in 1/s."""
    return density * drag_factor * inv_mass * rel_speed


def terminal_speed(net_force: float, density: float, drag_coefficient: float, area: float) -> float:
    """Closed-form terminal speed ``sqrt(2 |F| / (rho C_d A))`` under a constant force ``F``."""
    return float(np.sqrt(2.0 * abs(net_force) / (density * drag_coefficient * area)))
