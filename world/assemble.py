"""Models and states built directly from parts (no scenario file): for scripts, benches and tests.

>>> from shoal.world.terrain import flat
>>> model = make_model(flat(50.0, 20.0, 20.0), n=2)
>>> state = make_state(model, [[5.0, 5.0, -10.0], [15.0, 15.0, -20.0]])
>>> state.bodies.agent_pos.shape
(2, 3)

Contaminants and slick are disabled unless given; sensors default to a model whose suites
come from the kinds' ``sensors`` lists.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from shoal.world.bodies import BodyModel, initial_bodies
from shoal.world.contaminants import ContaminantModel, initial_particles
from shoal.world.kinds import KindSpec
from shoal.world.model import Features, Model
from shoal.world.physics.collision import CollisionModel
from shoal.world.sensors import SensorModel
from shoal.world.slick import SlickModel, SlickState, initial_slick
from shoal.world.state import State
from shoal.world.terrain import Terrain
from shoal.world.water import Profile, WaterModel


def uniform_water(temperature: float = 10.0, salinity: float = 35.0, **kw: Any) -> WaterModel:
    """Water with no thermocline or halocline (density then varies only with pressure)."""
    return WaterModel(
        temperature=Profile(temperature, temperature, 20.0, 30.0),
        salinity=Profile(salinity, salinity, 20.0, 30.0),
        **kw,
    )


def _slick_pair(slick: SlickModel | None) -> tuple[SlickModel, SlickState]:
    model = slick if slick is not None else SlickModel()
    return model, initial_slick(model)


def make_model(
    terrain: Terrain,
    kinds: Sequence[KindSpec] = (KindSpec("auv"),),
    agent_kinds: Sequence[str] | None = None,
    *,
    n: int = 1,
    water: WaterModel | None = None,
    dt: float = 0.01,
    gravity: float = 9.81,
    restitution: float = 1.0,
    features: Features | None = None,
    sensors: SensorModel | None = None,
    contaminants: ContaminantModel | None = None,
    slick: SlickModel | None = None,
    collision: CollisionModel | None = None,
) -> Model:
    """A model of ``n`` agents of the first kind (or of ``agent_kinds``) over ``terrain``."""
    features = features or Features()
    names = list(agent_kinds) if agent_kinds is not None else [kinds[0].name] * n
    bodies = BodyModel.from_kinds(kinds, names)
    if collision is None and features.collision:
        collision = CollisionModel.build(terrain, restitution)
    if sensors is None:
        sensors = SensorModel.from_config({}, {k.name: k for k in kinds}, where="testing")
    slick_model, _ = _slick_pair(slick)
    return Model(
        dt=dt,
        gravity=gravity,
        terrain=terrain,
        water=water or uniform_water(),
        bodies=bodies,
        collision=collision,  # type: ignore[arg-type]
        contaminants=contaminants or ContaminantModel(),
        slick=slick_model,
        sensors=sensors,
        features=features,
    )


def make_state(model: Model, pos: Any, **bodies_kw: Any) -> State:
    """Tick 0 with bodies at ``pos (N, 3)``; extra keywords go to :func:`initial_bodies`."""
    bodies_kw.setdefault("terrain", model.terrain)
    bodies = initial_bodies(model.bodies, np.asarray(pos, dtype=np.float64), **bodies_kw)
    return State(
        tick=0,
        time=0.0,
        bodies=bodies,
        particles=initial_particles(model.contaminants),
        slick=_slick_pair(model.slick)[1],
    )
