"""Batteries: drain from thrust, hotel load and the emitter; docking transfers between bodies.

Drain per step, for an agent whose process is alive (J):
``dE = (drain_coefficient * P_thrust + hotel_power + emit_power * emitting) * dt``, plus
``ping_energy`` per sonar ping (``shoal.world.sensors.sonar_command``), with ``P_thrust`` the
thrusters' power (docs/physics.md). The battery never goes below
zero; an empty battery disables thrust, fins, the emitter and docking (the body drifts).

Docking: a mobile vehicle ``i`` that commands ``dock = j`` transfers energy to the anchored node
``j`` when their surfaces are within the vehicle's ``dock_range``
(``|p_i - p_j| - r_i - r_j <= dock_range``). Per step it gives ``min(dock_rate * dt, E_i)``
and the node receives ``dock_efficiency`` times that (1.0 by default: energy is conserved
exactly; the rest is the documented loss), limited by the node's free capacity (the
vehicles docking one node share its free capacity in proportion to what they offer).
"""

from __future__ import annotations

import numpy as np

from shoal.world.bodies import BodyModel


def drain(battery: np.ndarray, power: np.ndarray, dt: float) -> np.ndarray:
    """New battery charges ``(N,)`` J after drawing ``power (N,)`` W for ``dt`` s (never < 0)."""
    return np.maximum(battery - power * dt, 0.0)


def dock(
    bodies: BodyModel,
    pos: np.ndarray,
    battery: np.ndarray,
    target: np.ndarray,
    can_act: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Apply docking transfers; return new ``battery (N,)`` and ``docked (N,)`` (target or -1)."""
    n = battery.shape[0]
    docked = np.full(n, -1, dtype=np.int64)
    donors = np.flatnonzero((target >= 0) & can_act & bodies.agent_mobile)
    if donors.size == 0:
        return battery, docked
    nodes = target[donors]
    gap = np.linalg.norm(pos[donors] - pos[nodes], axis=1)
    gap -= bodies.agent_radius[donors] + bodies.agent_radius[nodes]
    ok = (nodes != donors) & bodies.agent_anchored[nodes] & (gap <= bodies.agent_dock_range[donors])
    donors, nodes = donors[ok], nodes[ok]
    if donors.size == 0:
        return battery, docked
    offer = np.minimum(bodies.agent_dock_rate[donors] * dt, battery[donors])
    received = offer * bodies.agent_dock_efficiency[donors]
    demand = np.bincount(nodes, weights=received, minlength=n)
    room = np.maximum(bodies.agent_battery_capacity - battery, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(demand > room, room / demand, 1.0)
    scale = share[nodes]
    battery = battery.copy()
    np.subtract.at(battery, donors, offer * scale)
    np.add.at(battery, nodes, received * scale)
    docked[donors] = nodes
    return battery, docked
