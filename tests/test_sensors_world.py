"""Small worlds for the sensor tests, built from the real terrain, water and body models.

Other sensor test modules import :func:`make_world`; the tests here check the helper itself.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from shoal.world.bodies import BodyModel, initial_bodies
from shoal.world.contaminants import ContaminantModel, initial_particles
from shoal.world.kinds import KindSpec
from shoal.world.model import Features, Model
from shoal.world.sensors import SENSOR_NAMES, SensorModel
from shoal.world.state import State
from shoal.world.terrain import Terrain, flat
from shoal.world.water import WaterModel
from shoal.world.water.currents import CurrentField

ALL = tuple(SENSOR_NAMES)


def make_world(
    pos: Sequence[Sequence[float]],
    *,
    kinds: Mapping[str, Mapping[str, Any]] | None = None,
    agent_kinds: Sequence[str] | None = None,
    sensors: Mapping[str, Any] | None = None,
    terrain: Terrain | None = None,
    water: WaterModel | None = None,
    noise: bool = False,
    features: Features | None = None,
    **body: Any,
) -> tuple[Model, State]:
    """A model and state with agents at ``pos``; by default one kind carrying every sensor.

    ``body`` overrides BodyState fields (``heading=...``, ``vel=...``, ``agent_acc=...``).
    With ``noise=False`` every noise source is off (detection probability stays).
    """
    pos = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
    n = pos.shape[0]
    kinds = kinds or {"auv": {"radius": 0.5, "sensors": list(ALL)}}
    specs = [KindSpec.from_config(name, table, where=f"test: kinds.{name}")
             for name, table in kinds.items()]
    agent_kinds = list(agent_kinds or [specs[0].name] * n)
    bodies = BodyModel.from_kinds(specs, agent_kinds)
    sensor_model = SensorModel.from_config(sensors or {}, specs, where="test: sensors")
    if not noise:
        sensor_model = sensor_model.without_noise()
    terrain = terrain if terrain is not None else flat(depth=50.0, size_x=512.0, size_y=512.0)
    contaminants = ContaminantModel()
    model = Model(
        dt=0.01, gravity=9.81, terrain=terrain, water=water or WaterModel(), bodies=bodies,
        collision=None, contaminants=contaminants, slick=None, sensors=sensor_model,
        features=features or Features(contaminants=False, slick=False),
    )
    init_keys = {"heading", "pitch", "vel", "battery", "alive"}
    state_b = initial_bodies(bodies, pos, **{k: v for k, v in body.items() if k in init_keys})
    extra = {k: np.asarray(v) for k, v in body.items() if k not in init_keys}
    if extra:
        state_b = replace(state_b, **extra)
    state = State(tick=0, time=0.0, bodies=state_b, particles=initial_particles(contaminants),
                  slick=None)
    return model, state


def test_make_world_lays_out_agents_and_kinds() -> None:
    model, state = make_world([[1, 2, -3], [4, 5, -6]], heading=[0.1, 0.2])
    assert model.num_agents == 2
    assert state.bodies.agent_heading.tolist() == [0.1, 0.2]
    assert model.sensors.suite("auv") == frozenset(ALL)


def test_current_field_helper_constant() -> None:
    water = WaterModel(current=CurrentField.constant([0.3, -0.1, 0.0]))
    np.testing.assert_allclose(water.current_at(np.zeros((2, 3)), 0.0), [[0.3, -0.1, 0.0]] * 2)
