"""The dynamics phase as one compiled (numba) pass over the bodies.

The same physics as the vectorised references (``tests/reference/fins.py``, ``thrust.py``,
``dynamics.py``; see :func:`shoal.world.physics.dynamics.advance`), body by body: fins turn the
heading, the pitch and the velocity through the water (:func:`steer`); buoyancy, thrust
(:func:`thrust`) and linearly implicit drag give the new velocity; the speed cap scales it
down. One call instead of some fifty small numpy operations per step, which is most of a small
swarm's step. Results agree with the vectorised functions to rounding (the tests of the
dynamics check the closed forms through this kernel).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import DTypeLike


@numba.njit(cache=True, nogil=True)
def advance_bodies(vel, heading, pitch, density, current, thrust_cmd, fin_cmd, fin_gain,
                   pitch_max, volume_per_mass, added_mass, inv_mass, drag_per_mass, thrust_max,
                   static_speed, speed_max, gravity, dt, new_vel, new_heading, new_pitch,
                   power):
    """Fill ``new_vel (N, 3)``, ``new_heading``, ``new_pitch`` and ``power (N,)``.

    ``current``, ``thrust_cmd`` and ``fin_cmd`` have zero rows when absent (still water, no
    thrust, no fins). The forces accelerate the body and the water it carries along: each
    is divided by m (1 + C_a ρ V / m), ``added_mass`` being C_a.
    """
    still = current.shape[0] == 0
    thrusting = thrust_cmd.shape[0] > 0
    steering = fin_cmd.shape[0] > 0
    for i in range(vel.shape[0]):
        cx = cy = cz = 0.0
        if not still:
            cx, cy, cz = current[i, 0], current[i, 1], current[i, 2]
        rx, ry, rz = vel[i, 0] - cx, vel[i, 1] - cy, vel[i, 2] - cz
        speed = math.sqrt(rx * rx + ry * ry + rz * rz)
        h, p = heading[i], pitch[i]
        if steering:
            rx, ry, rz, h, p = steer(rx, ry, rz, h, p, fin_gain[i] * speed * dt, fin_cmd[i, 0],
                                     fin_cmd[i, 1], pitch_max[i])
        if steering:
            vx, vy, vz = rx + cx, ry + cy, rz + cz
        else:
            vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
        inertia = 1.0 / (1.0 + added_mass[i] * density[i] * volume_per_mass[i])  # m / (m + m_a)
        vz += (density[i] * volume_per_mass[i] - 1.0) * (gravity * dt) * inertia
        if thrusting:
            dvx, dvy, dvz, power[i] = thrust(thrust_cmd, thrust_max, i, h, p, rx, ry, rz,
                                             inv_mass[i] * dt * inertia, static_speed[i])
            vx += dvx
            vy += dvy
            vz += dvz
        drag = density[i] * drag_per_mass[i] * speed * dt * inertia
        vx, vy, vz = vx + drag * cx, vy + drag * cy, vz + drag * cz
        vx, vy, vz = vx / (1.0 + drag), vy / (1.0 + drag), vz / (1.0 + drag)
        speed2 = vx * vx + vy * vy + vz * vz
        cap = speed_max[i]
        if speed2 > cap * cap:
            shrink = cap / math.sqrt(speed2)
            vx, vy, vz = vx * shrink, vy * shrink, vz * shrink
        new_vel[i, 0], new_vel[i, 1], new_vel[i, 2] = vx, vy, vz
        new_heading[i], new_pitch[i] = h, p


@numba.njit(cache=True, nogil=True)
def steer(rx, ry, rz, h, p, rate, yaw_cmd, pitch_cmd, pitch_max):
    """Fins of one body: heading and pitch turned by ``rate`` x the commands.

    The velocity through the water ``(rx, ry, rz)`` turns with them; returns the new
    ``rx, ry, rz, h, p``.
    """
    d_yaw = rate * yaw_cmd
    h = h + d_yaw
    if abs(h) > math.pi:
        h = (h + math.pi) % (2.0 * math.pi) - math.pi
    c, s = math.cos(d_yaw), math.sin(d_yaw)
    rx, ry = rx * c - ry * s, rx * s + ry * c
    if pitch_cmd != 0.0:
        p_new = min(max(p + rate * pitch_cmd, -pitch_max), pitch_max)
        ch, sh = math.cos(h), math.sin(h)
        bx, by = rx * ch + ry * sh, ry * ch - rx * sh  # along the heading, to the left
        c, s = math.cos(p_new - p), math.sin(p_new - p)
        bx, rz = bx * c - rz * s, bx * s + rz * c
        rx, ry = bx * ch - by * sh, bx * sh + by * ch
        p = p_new
    return rx, ry, rz, h, p


@numba.njit(cache=True, nogil=True)
def thrust(thrust_cmd, thrust_max, i, h, p, rx, ry, rz, scale, u0):
    """Thrust of body ``i`` at heading ``h`` and pitch ``p``: velocity change and power.

    ``scale`` is dt / mass; the power is against the flow through the water ``(rx, ry, rz)``.
    """
    fx = thrust_cmd[i, 0] * thrust_max[i, 0]
    fy = thrust_cmd[i, 1] * thrust_max[i, 1]
    fz = thrust_cmd[i, 2] * thrust_max[i, 2]
    ch, sh = math.cos(h), math.sin(h)
    cp, sp = math.cos(p), math.sin(p)
    plane_x, plane_z = fx * cp - fz * sp, fx * sp + fz * cp
    bx, by = rx * ch + ry * sh, ry * ch - rx * sh
    ax, az = bx * cp + rz * sp, rz * cp - bx * sp
    power = abs(fx) * (abs(ax) + u0) + abs(fy) * (abs(by) + u0) + abs(fz) * (abs(az) + u0)
    dvx, dvy = (plane_x * ch - fy * sh) * scale, (plane_x * sh + fy * ch) * scale
    return dvx, dvy, plane_z * scale, power


@numba.njit(cache=True, nogil=True)
def wall_bodies(pos, vel, radius, x_min, y_min, x_max, y_max, moved):
    """:func:`shoal.world.physics.bounds.world_edges` in one pass; returns how many moved.

    A centre closer than its radius to an edge is put back on the shrunk bound and its
    outward velocity is killed; ``moved[i]`` says whether body ``i`` was put back.
    """
    count = 0
    for i in range(pos.shape[0]):
        r = radius[i]
        hit = False
        for axis in range(2):
            lo = (x_min if axis == 0 else y_min) + r
            hi = (x_max if axis == 0 else y_max) - r
            x = pos[i, axis]
            under, over = x < lo, x > hi
            if under:
                pos[i, axis] = lo
                vel[i, axis] = max(vel[i, axis], 0.0)
            if over:
                pos[i, axis] = hi
                vel[i, axis] = min(vel[i, axis], 0.0)
            hit = hit or under or over
        moved[i] = hit
        count += hit
    return count


NO_VECTORS = np.zeros((0, 3))
NO_FINS = np.zeros((0, 2))
NO_POWER = np.zeros(0)


def kernel_array(values: object, dtype: DTypeLike = np.float64) -> np.ndarray:
    """``values`` as the one array type the world's kernels are compiled for (copied if not).

    float64 (or ``dtype``: int64, bool), C-contiguous and writable: a read-only, strided or
    differently typed array would make numba compile a new version of a kernel, mid-run.
    """
    if (type(values) is np.ndarray and values.dtype == dtype and values.flags.c_contiguous
            and values.flags.writeable):
        return values
    return np.array(values, dtype=dtype, order="C")


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now rather than in the first step."""
    one = np.ones(1)
    vec = np.zeros((1, 3))
    for current, thrust, fins, power in ((NO_VECTORS, NO_VECTORS, NO_FINS, NO_POWER),
                                         (vec, np.ones((1, 3)), np.ones((1, 2)), np.zeros(1))):
        advance_bodies(vec.copy(), np.zeros(1), np.zeros(1), one * 1025.0, current, thrust, fins,
                       one, one, one * 1e-3, one * 0.5, one, one * 1e-3, np.ones((1, 3)), one,
                       one * 2.0,
                       9.81, 0.01, np.empty((1, 3)), np.empty(1), np.empty(1), power)
    wall_bodies(np.zeros((1, 3)), np.zeros((1, 3)), one, 0.0, 0.0, 1.0, 1.0,
                np.zeros(1, dtype=np.bool_))
    from shoal.world.physics import contacts  # the step's next kernel, warmed with this one

    contacts.warm_up()
