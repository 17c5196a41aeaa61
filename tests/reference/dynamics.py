"""The vectorised numpy formulation of the dynamics pass (the tests' reference).

:func:`advance_numpy` computes with numpy what the compiled
:func:`shoal.world.physics.dynamics.advance` computes (fins, buoyancy, thrust and its power,
implicit drag, speed cap); tests/test_dynamics_kernel.py checks that both agree to rounding.
"""

from __future__ import annotations

import numpy as np

from reference import fins, thrust
from shoal.world.bodies import BodyModel
from shoal.world.physics.bounds import cap_speed
from shoal.world.physics.dynamics import Motion


def advance_numpy(
    bodies: BodyModel,
    vel: np.ndarray,
    heading: np.ndarray,
    pitch: np.ndarray,
    density: np.ndarray,
    current: np.ndarray | None,
    thrust_cmd: np.ndarray | None,
    fin_cmd: np.ndarray | None,
    gravity: float,
    dt: float,
) -> Motion:
    """One step of dynamics; commands are already masked (zero rows for agents that can't act).

    ``current`` None means still water; ``thrust_cmd``/``fin_cmd`` None mean no actuation.
    The vectorised reference of :func:`advance` (tests compare the two).
    """
    rel = vel if current is None else vel - current
    rel_speed = np.sqrt(np.einsum("ij,ij->i", rel, rel))
    if fin_cmd is not None:
        heading, pitch, rel = fins.turn(
            heading,
            pitch,
            rel,
            rel_speed,
            fin_cmd,
            bodies.agent_fin_gain,
            bodies.agent_pitch_max,
            dt,
        )
        vel = rel if current is None else rel + current
    # every force moves the body and its added mass m_a = C_a rho V: divide by m + m_a
    inertia = 1.0 / (1.0 + bodies.agent_added_mass * density * bodies.agent_volume_per_mass)
    # buoyancy: dv_z = dt (rho V - m) g / (m + m_a) = dt g (rho V/m - 1) m / (m + m_a)
    rhs = vel.copy()  # vel may be the input state's array, or rel (read by thrust below)
    rhs[:, 2] += (density * bodies.agent_volume_per_mass - 1.0) * (gravity * dt) * inertia
    power = None
    if thrust_cmd is not None:
        force, power = thrust.thrust_and_power(
            thrust_cmd,
            bodies.agent_thrust_max,
            heading,
            pitch,
            rel,
            bodies.agent_thrust_power_speed,
        )
        force *= (bodies.agent_inv_mass * inertia)[:, None] * dt
        rhs += force
    # drag rate c dt = dt rho (C_d A / 2) |u| / m
    rate = density * bodies.agent_drag_per_mass * rel_speed * dt * inertia
    if current is not None:
        rhs += rate[:, None] * current
    rhs /= (1.0 + rate)[:, None]
    new_vel = rhs
    cap_speed(new_vel, bodies.agent_speed_max, bodies.agent_speed_max_sq)
    return Motion(vel=new_vel, heading=heading, pitch=pitch, thrust_power=power)
