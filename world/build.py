"""Scenario -> world model and initial state: compose every sub-model's ``from_config``.

    from shoal.scenarios import load
    from shoal.world.build import build_model, build_initial_state
    scenario = load("explorer_supporters")
    model = build_model(scenario)
    state = build_initial_state(model, scenario)

Random streams are derived from ``[simulation] seed`` by name (``shoal.rng.stream``): terrain
``"terrain"``, water ``"water"``, placement ``"placement"``; so the terrain of a seed does not
change when, say, an agent group is added. A sub-table given while its feature is switched off
(``[features] contaminants = false``) is still validated, but the disabled model is used.
"""

from __future__ import annotations

import numpy as np

from shoal.rng import stream
from shoal.scenarios import Scenario
from shoal.scenarios.placement import place
from shoal.world.bodies import BodyModel, initial_bodies
from shoal.world.contaminants import ContaminantModel, initial_particles
from shoal.world.dissolved import DissolvedModel, initial_dissolved
from shoal.world.kinds import KindSpec
from shoal.world.model import Model
from shoal.world.physics.collision import CollisionModel
from shoal.world.precompile import warm_up
from shoal.world.sensors import SensorModel
from shoal.world.slick import SlickModel, initial_slick
from shoal.world.slick.response import OilTools
from shoal.world.state import State
from shoal.world.terrain import Terrain, terrain_from_config
from shoal.world.water import WaterModel


def build_kinds(scenario: Scenario) -> tuple[KindSpec, ...]:
    """Every ``[kinds.<name>]`` as a KindSpec, in declaration order."""
    return tuple(KindSpec.from_config(name, dict(table), where=scenario.where(f"kinds.{name}"))
                 for name, table in scenario.kinds.items())


def build_terrain(scenario: Scenario) -> Terrain:
    """The ``[terrain]`` table's heightfield (relative paths from the scenario's folder)."""
    return terrain_from_config(dict(scenario.terrain), where=scenario.where("terrain"),
                               base_dir=scenario.base_dir,
                               rng=stream(scenario.simulation.seed, "terrain"))


def build_model(scenario: Scenario, *, terrain: Terrain | None = None,
                warm: bool = True) -> Model:
    """The frozen :class:`Model` the scenario describes (``terrain`` reuses a built one).

    ``warm=False`` skips compiling the sensor kernels (``shoal check`` only validates).
    """
    seed = scenario.simulation.seed
    features = scenario.features
    terrain = terrain if terrain is not None else build_terrain(scenario)
    water = WaterModel.from_config(dict(scenario.water), where=scenario.where("water"),
                                   deepest=max(0.0, -float(terrain.min_height)),
                                   rng=stream(seed, "water"))
    kinds = build_kinds(scenario)
    bodies = BodyModel.from_kinds(kinds, scenario.agent_kinds)
    collision = CollisionModel.build(terrain, scenario.world.restitution)
    contaminants = ContaminantModel()
    if scenario.contaminants:
        parsed = ContaminantModel.from_config(dict(scenario.contaminants),
                                              where=scenario.where("contaminants"))
        if features.contaminants:
            contaminants = parsed
    slick = SlickModel()
    if scenario.slick or (features.slick and contaminants.active):
        parsed_slick = SlickModel.from_config(dict(scenario.slick), where=scenario.where("slick"))
        if features.slick:
            slick = parsed_slick
    dissolved = None
    if scenario.dissolved:
        parsed_field = DissolvedModel.from_config(
            dict(scenario.dissolved), terrain=terrain, where=scenario.where("dissolved"),
            leaks=contaminants.sources if contaminants.active else ())
        if features.dissolved:
            dissolved = parsed_field
    sensors = SensorModel.from_config(dict(scenario.sensors), kinds,
                                      where=scenario.where("sensors"))
    model = Model(dt=scenario.clock.cycle, gravity=scenario.world.gravity, terrain=terrain,
                  water=water, bodies=bodies, collision=collision, contaminants=contaminants,
                  slick=slick, sensors=sensors, features=features, dissolved=dissolved,
                  oil_tools=OilTools.from_bodies(bodies))
    if warm:
        warm_up(model)  # compile or load every kernel of the tick now, not in the first tick
    return model


def initial_poses(model: Model, scenario: Scenario,
                  rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(N, 3)`` and headings ``(N,)`` of every agent from the groups' placements."""
    rng = rng if rng is not None else stream(scenario.simulation.seed, "placement")
    pos = np.empty((scenario.num_agents, 3))
    heading = np.empty(scenario.num_agents)
    for group in scenario.agents:
        p, h = place(group.placement, group.count, model.terrain.height_at, rng)
        pos[group.first_id:group.first_id + group.count] = p
        heading[group.first_id:group.first_id + group.count] = h
    return pos, heading


def build_initial_state(model: Model, scenario: Scenario,
                        rng: np.random.Generator | None = None) -> State:
    """Tick 0: bodies at their placements, at rest; no droplets; an empty slick.

    ``rng`` draws the placements (default ``stream(seed, "placement")``).
    """
    pos, heading = initial_poses(model, scenario, rng)
    bodies = initial_bodies(model.bodies, pos, heading, terrain=model.terrain)
    dissolved = None
    if model.dissolved is not None:
        water = model.water
        moving = model.features.currents and not water.current.is_still
        dissolved = initial_dissolved(model.dissolved, water.current_at if moving else None)
    return State(tick=0, time=0.0, bodies=bodies, particles=initial_particles(model.contaminants),
                 slick=initial_slick(model.slick), dissolved=dissolved)
