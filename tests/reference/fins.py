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
    """New ``heading``, ``pitch`` and rotated ``rel_vel`` after one step of fin action.

    Rotations are written as complex multiplications (few array operations per step): the
    horizontal velocity ``u_x + i u_y`` turns by ``exp(i d_yaw)``; for pitch, the velocity is
    taken into the heading's vertical plane, ``(along + i u_z)`` turns by ``exp(i d_pitch)``,
    and comes back.
    """
    rate = fin_gain * rel_speed * dt
    d_yaw = rate * fins[:, 0]
    new_heading = heading + d_yaw
    if np.abs(new_heading).max(initial=0.0) > np.pi:
        new_heading = np.mod(new_heading + np.pi, 2.0 * np.pi) - np.pi
    horizontal = (rel_vel[:, 0] + 1j * rel_vel[:, 1]) * np.exp(1j * d_yaw)
    vertical = rel_vel[:, 2]
    new_pitch = pitch
    if fins[:, 1].any():
        new_pitch = np.minimum(np.maximum(pitch + rate * fins[:, 1], -pitch_max), pitch_max)
        facing = np.exp(1j * new_heading)
        body = horizontal * facing.conjugate()  # along the heading + i to the left
        plane = (body.real + 1j * vertical) * np.exp(1j * (new_pitch - pitch))
        horizontal = (plane.real + 1j * body.imag) * facing
        vertical = plane.imag
    out = np.empty_like(rel_vel)
    out[:, 0] = horizontal.real
    out[:, 1] = horizontal.imag
    out[:, 2] = vertical
    return new_heading, new_pitch, out
