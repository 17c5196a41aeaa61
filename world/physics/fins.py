"""Fins: a moving body turns; a body at rest in the water does not.

With ``s = |u_rel|`` the speed through the water and fin commands ``(yaw, pitch)`` in [-1, 1]:

- ``d psi / dt = fin_gain * s * yaw``
- ``d theta / dt = fin_gain * s * pitch``, with ``theta`` held within ``[-pitch_max, pitch_max]``.

The fins' lift turns the velocity through the water with the body (a coordinated turn): the
relative velocity is rotated by the same yaw angle about the vertical and by the same pitch
angle about the body's left axis, so speed through the water is unchanged by the turn.
"""

from __future__ import annotations

import numpy as np


def turn(
    heading: np.ndarray,
    pitch: np.ndarray,
    rel_vel: np.ndarray,
    rel_speed: np.ndarray,
    fins: np.ndarray,
    fin_gain: np.ndarray,
    pitch_max: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """New ``heading``, ``pitch`` and rotated ``rel_vel`` after one step of fin action."""
    rate = fin_gain * rel_speed * dt
    d_yaw = rate * fins[:, 0]
    new_pitch = np.clip(pitch + rate * fins[:, 1], -pitch_max, pitch_max)
    d_pitch = new_pitch - pitch
    new_heading = np.mod(heading + d_yaw + np.pi, 2.0 * np.pi) - np.pi
    # yaw: rotate about +z
    c, s = np.cos(d_yaw), np.sin(d_yaw)
    ux = c * rel_vel[:, 0] - s * rel_vel[:, 1]
    uy = s * rel_vel[:, 0] + c * rel_vel[:, 1]
    uz = rel_vel[:, 2]
    # pitch: nose up by d_pitch is a rotation by -d_pitch about the left axis
    # k = (-sin psi, cos psi, 0) (Rodrigues: u' = u cos a + (k x u) sin a + k (k.u)(1 - cos a))
    kx, ky = -np.sin(new_heading), np.cos(new_heading)
    ca, sa = np.cos(d_pitch), -np.sin(d_pitch)
    kdotu = (kx * ux + ky * uy) * (1.0 - ca)
    out = np.empty_like(rel_vel)
    out[:, 0] = ca * ux + sa * (ky * uz) + kdotu * kx
    out[:, 1] = ca * uy - sa * (kx * uz) + kdotu * ky
    out[:, 2] = ca * uz + sa * (kx * uy - ky * ux)
    return new_heading, new_pitch, out
