"""The sonar as an actuator: who pings, where the fan points, and what a ping costs.

The paper (§2.4) counts the sonar among the actuators: an agent decides when to ping and where
to look. An act's ``sonar_ping`` (protocol/SPEC.md §4.4) puts the agent's sonar under its
command, from that act until the agent joins again: from then on the sonar reads only on the
sense that follows a ping (the act of tick ``t`` pings; the sense of ``t + 1`` carries the
echo), and every other sense says "no reading" in the sonar's dropout form (``max_range`` on
every beam). Each ping draws ``[sensors.sonar] ping_energy`` joules from the battery, as the
emitter draws its power; an agent whose battery is empty cannot ping. An agent that never sends
``sonar_ping`` keeps the always-on sonar of before: a reading on every sense, at no energy
cost (its power is part of the kind's ``hotel_power``), so a scenario and its agents that know
nothing of pings run bit for bit as they did.

``sonar_steer = [yaw, pitch]`` (fractions in [-1, 1] of ``steer_max``) turns the whole fan for
the reading of the next sense, in either mode: the fan pans about the vertical and tilts about
its own horizontal axis, so a beam's direction is the body's with ``heading + yaw`` and
``pitch + pitch`` (for a level body exactly a body-mounted pan-tilt head). Like thrust and fins
it acts for the tick it is sent in: an act without it leaves the fan centred.

:class:`SonarCommand` is the state this adds to the world (``State.sonar``); it stays ``None``,
and costs nothing, until some agent commands or steers its sonar.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.world.sensors.plan import plan_for


@dataclass(frozen=True, eq=False)
class SonarCommand:
    """Per-agent sonar commands after a step (arrays over all N agents; never mutated)."""

    commanded: np.ndarray
    """``(N,)`` bool: the agent has sent ``sonar_ping`` since it joined (reads only on pings)."""
    pinged: np.ndarray
    """``(N,)`` bool: the agent pinged in the last step (its next sense carries the echo)."""
    steer: np.ndarray
    """``(N, 2)`` rad: the fan's yaw and pitch offset for the next reading."""

    def listening(self) -> np.ndarray:
        """``(N,)`` bool: the agents whose next sense carries a sonar reading."""
        return ~self.commanded | self.pinged


def command(model: Any, before: SonarCommand | None, actions: Any,
            acting: np.ndarray) -> SonarCommand | None:
    """The sonar commands after this step's ``actions`` (``acting``: alive, powered, acted).

    Only carriers of the sonar command one; a ping needs an agent that can act this tick.
    ``None`` when no agent commands, pings or steers (the always-on sonar of every agent).
    """
    if before is None and not (actions.sonar_set.any() or actions.sonar_steer.any()):
        return None
    carrier = plan_for(model.sensors, model.bodies).carrier_mask["sonar"]
    commanding = actions.sonar_set & actions.present & carrier
    commanded = commanding if before is None else before.commanded | commanding
    pinged = actions.sonar_ping & acting & carrier
    steered = actions.present & carrier
    if not (commanded.any() or (actions.sonar_steer[steered] != 0.0).any()):
        return None
    limit = np.radians(np.asarray(model.sensors.sonar.steer_max, dtype=np.float64))
    steer = np.where(steered[:, None], actions.sonar_steer * limit, 0.0)
    return SonarCommand(commanded=commanded, pinged=pinged, steer=steer)


def ping_power(model: Any, sonar: SonarCommand | None, dt: float) -> np.ndarray | float:
    """``(N,)`` W drawn by this step's pings (``ping_energy / dt`` per ping), or 0.0."""
    if sonar is None or not sonar.pinged.any():
        return 0.0
    return sonar.pinged * (float(model.sensors.sonar.ping_energy) / dt)


def rejoined(sonar: SonarCommand | None, ids: Any) -> SonarCommand | None:
    """``sonar`` with the agents ``ids`` back to the always-on sonar (their slot changed hands)."""
    ids = list(ids)
    if sonar is None or not sonar.commanded[ids].any():
        return sonar
    commanded = sonar.commanded.copy()
    commanded[ids] = False
    return SonarCommand(commanded=commanded, pinged=sonar.pinged, steer=sonar.steer)
