"""Thrusters along the three body axes, force-limited, and the power they draw.

Body axes from heading ``psi`` (yaw, counter-clockwise from east) and pitch ``theta`` (nose up):

- forward ``f = (cos theta cos psi, cos theta sin psi, sin theta)``
- left    ``l = (-sin psi, cos psi, 0)``
- up      ``u = f x l = (-sin theta cos psi, -sin theta sin psi, cos theta)``

A command ``c (N, 3)`` in [-1, 1] gives axis forces ``F_k = c_k * thrust_max_k`` and the world
force ``F = F_x f + F_y l + F_z u``.

Thrust power (W) is defined as ``P = sum_k |F_k| (|u_rel . e_k| + u0)``: force times the flow
speed through each thruster, plus a static term with ``u0 = thrust_power_speed`` (m/s) so that
holding station against buoyancy or a current also costs energy. The battery draws
``drain_coefficient * P`` (the inverse of the propulsive efficiency) for it.
"""

from __future__ import annotations

import numpy as np


def body_axes(heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """The body axes as an ``(N, 3, 3)`` array: ``axes[i, k]`` is axis k (f, l, u) of body i."""
    cp, sp = np.cos(heading), np.sin(heading)
    ct, st = np.cos(pitch), np.sin(pitch)
    axes = np.empty((heading.shape[0], 3, 3))
    axes[:, 0, 0] = ct * cp
    axes[:, 0, 1] = ct * sp
    axes[:, 0, 2] = st
    axes[:, 1, 0] = -sp
    axes[:, 1, 1] = cp
    axes[:, 1, 2] = 0.0
    axes[:, 2, 0] = -st * cp
    axes[:, 2, 1] = -st * sp
    axes[:, 2, 2] = ct
    return axes


def thrust_forces(command: np.ndarray, thrust_max: np.ndarray, axes: np.ndarray) -> tuple:
    """Axis forces ``(N, 3)`` N and the world-frame thrust ``(N, 3)`` N."""
    axis_force = command * thrust_max
    return axis_force, np.einsum("ik,ikj->ij", axis_force, axes)


def thrust_power(
    axis_force: np.ndarray, rel_vel: np.ndarray, axes: np.ndarray, static_speed: np.ndarray
) -> np.ndarray:
    """Thrust power ``(N,)`` W: ``sum_k |F_k| (|u_rel . e_k| + u0)``."""
    flow = np.abs(np.einsum("ij,ikj->ik", rel_vel, axes)) + static_speed[:, None]
    return np.einsum("ik,ik->i", np.abs(axis_force), flow)


def thrust_and_power(
    command: np.ndarray,
    thrust_max: np.ndarray,
    heading: np.ndarray,
    pitch: np.ndarray,
    rel_vel: np.ndarray,
    static_speed: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame thrust ``(N, 3)`` N and thrust power ``(N,)`` W in few array operations.

    The same as :func:`thrust_forces` and :func:`thrust_power`, with the rotations written as
    complex multiplications: pitch turns ``(F_x + i F_z)`` by ``exp(i theta)``, heading turns
    ``(along + i F_y)`` by ``exp(i psi)``; the flow is taken into the body frame the other way.
    """
    axis_force = command * thrust_max
    pitch_turn = np.exp(1j * pitch)
    heading_turn = np.exp(1j * heading)
    plane = (axis_force[:, 0] + 1j * axis_force[:, 2]) * pitch_turn
    ground = (plane.real + 1j * axis_force[:, 1]) * heading_turn
    force = np.empty_like(rel_vel)
    force[:, 0] = ground.real
    force[:, 1] = ground.imag
    force[:, 2] = plane.imag
    body = (rel_vel[:, 0] + 1j * rel_vel[:, 1]) * heading_turn.conjugate()
    body_plane = (body.real + 1j * rel_vel[:, 2]) * pitch_turn.conjugate()
    flow = np.empty_like(rel_vel)
    flow[:, 0] = body_plane.real
    flow[:, 1] = body.imag
    flow[:, 2] = body_plane.imag
    np.abs(flow, out=flow)
    flow += static_speed[:, None]
    power = np.einsum("ij,ij->i", np.abs(axis_force), flow)
    return force, power
