"""The integrator: forces to a new velocity, semi-implicit (symplectic) Euler.

Per step of ``dt``, from state ``(x_n, v_n)``:

1. fins turn the body and its velocity through the water;
2. ``a = (F_buoyancy + F_thrust) / m``;
3. ``v_{n+1} = (v_n + dt a + dt c w) / (1 + dt c)`` with the drag rate
   ``c = rho (C_d A / 2) |u| / m`` frozen at the start of the step (drag is linearly implicit,
   the other forces explicit: stable for small light bodies, and its fixed point is exactly
   the terminal velocity);
4. the speed cap, then the position update ``x_{n+1} = x_n + dt v_{n+1}``, which the collision
   phase carries out as a sweep.

Semi-implicit Euler is first order but symplectic (no energy drift in free flight), costs one
force evaluation per step, and — with implicit drag — is stable at any ``dt`` for the stiff
drag of small bodies; terminal velocities are its exact fixed points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoal.world.bodies import BodyModel
from shoal.world.physics import kernel


@dataclass(frozen=True, eq=False)
class Motion:
    """Result of the dynamics phase for all N bodies."""

    vel: np.ndarray  # (N, 3) m/s, v_{n+1} (speed-capped)
    heading: np.ndarray  # (N,) rad
    pitch: np.ndarray  # (N,) rad
    thrust_power: np.ndarray | None  # (N,) W, None when nothing thrusts


def advance(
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
    One compiled pass (:func:`shoal.world.physics.kernel.advance_bodies`); the same as the
    vectorised formulation of ``tests/reference/dynamics.py`` to rounding. Without fins the
    heading and pitch arrays are returned as they came.
    """
    n = vel.shape[0]
    arr = kernel.kernel_array
    new_vel = np.empty((n, 3))
    new_heading = np.empty(n)
    new_pitch = np.empty(n)
    power = np.zeros(n) if thrust_cmd is not None else kernel.NO_POWER
    kernel.advance_bodies(
        arr(vel), arr(heading), arr(pitch), arr(density),
        kernel.NO_VECTORS if current is None else arr(current),
        kernel.NO_VECTORS if thrust_cmd is None else arr(thrust_cmd),
        kernel.NO_FINS if fin_cmd is None else arr(fin_cmd),
        arr(bodies.agent_fin_gain), arr(bodies.agent_pitch_max),
        arr(bodies.agent_volume_per_mass), arr(bodies.agent_added_mass),
        arr(bodies.agent_inv_mass),
        arr(bodies.agent_drag_per_mass), arr(bodies.agent_thrust_max),
        arr(bodies.agent_thrust_power_speed), arr(bodies.agent_speed_max), float(gravity),
        float(dt), new_vel, new_heading, new_pitch, power,
    )  # fmt: skip
    if fin_cmd is None:
        new_heading, new_pitch = heading, pitch
    return Motion(vel=new_vel, heading=new_heading, pitch=new_pitch,
                  thrust_power=power if thrust_cmd is not None else None)
