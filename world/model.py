"""The frozen world model: everything that is constant for a run.

The model is composed of one sub-model per physical concern, each owned by its own module:

- ``terrain``      :class:`shoal.world.terrain.Terrain` — heightfield, spacing, origin.
- ``water``        :class:`shoal.world.water.WaterModel` — density, temperature, salinity
  profiles and the current field.
- ``bodies``       :class:`shoal.world.bodies.BodyModel` — per-agent constants (arrays of
  shape ``(N,)`` or ``(N, 3)``): kind, mass, radius, volume, drag, thrust and speed limits.
- ``collision``    :class:`shoal.world.physics.collision.CollisionModel` — the terrain's FCL
  BVH and the restitution coefficient.
- ``contaminants`` :class:`shoal.world.contaminants.ContaminantModel` — droplet sources.
- ``slick``        :class:`shoal.world.slick.SlickModel` — the surface weight–spring mesh.
- ``dissolved``    :class:`shoal.world.dissolved.DissolvedModel` or None — the dissolved field.
- ``sensors``      :class:`shoal.world.sensors.SensorModel` — per-kind suites and noise.
- ``oil_tools``    :class:`shoal.world.slick.response.OilTools` or None — skimmers and
  dispersant sprayers per agent (None: no kind carries one).
- ``features``     :class:`Features` — switches that turn whole features off to speed a run up.

Coordinates: metres and seconds, x east, y north, z up, sea level at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from shoal.world.bodies import BodyModel
    from shoal.world.contaminants import ContaminantModel
    from shoal.world.dissolved import DissolvedModel
    from shoal.world.physics.collision import CollisionModel
    from shoal.world.sensors import SensorModel
    from shoal.world.slick import SlickModel
    from shoal.world.slick.response import OilTools
    from shoal.world.terrain import Terrain
    from shoal.world.water import WaterModel


@dataclass(frozen=True)
class Features:
    """Switches for whole features; turning one off skips its cost in every step."""

    collision: bool = True
    contacts: bool = True
    currents: bool = True
    contaminants: bool = True
    slick: bool = True
    dissolved: bool = True
    surface: bool = True
    docking: bool = True


@dataclass(frozen=True)
class Model:
    """Everything constant for a run. ``dt`` is the simulated length of one cycle in seconds."""

    dt: float
    gravity: float
    terrain: Terrain
    water: WaterModel
    bodies: BodyModel
    collision: CollisionModel
    contaminants: ContaminantModel
    slick: SlickModel
    sensors: SensorModel
    features: Features = Features()
    dissolved: DissolvedModel | None = None  # None: no [dissolved] table, no field
    oil_tools: OilTools | None = None  # None: no kind carries a skimmer or a dispersant

    @property
    def num_agents(self) -> int:
        return int(self.bodies.agent_mass.shape[0])
