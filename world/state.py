"""The world state: everything that changes from tick to tick.

Like the model, the state is composed of one sub-state per concern, each a frozen dataclass of
arrays (structure of arrays; a dead agent is masked, never removed):

- ``bodies``    :class:`shoal.world.bodies.BodyState` — ``agent_pos (N, 3)``, ``agent_vel (N, 3)``,
  heading, battery, alive mask, last acceleration and impacts.
- ``particles`` :class:`shoal.world.contaminants.ParticleState` — contaminant droplets.
- ``slick``     :class:`shoal.world.slick.SlickState` — the surface slick mesh.
- ``dissolved`` :class:`shoal.world.dissolved.DissolvedState` or None — the dissolved field.
- ``sonar``     :class:`shoal.world.sensors.sonar_command.SonarCommand` or None — the agents'
  pings and fan offsets (None while every sonar is always on and centred).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from shoal.world.bodies import BodyState
    from shoal.world.contaminants import ParticleState
    from shoal.world.dissolved import DissolvedState
    from shoal.world.sensors.sonar_command import SonarCommand
    from shoal.world.slick import SlickState


@dataclass(frozen=True)
class State:
    """One tick of the world. ``time`` is simulated seconds, ``tick`` counts completed steps."""

    tick: int
    time: float
    bodies: BodyState
    particles: ParticleState
    slick: SlickState
    dissolved: DissolvedState | None = None
    sonar: SonarCommand | None = None
