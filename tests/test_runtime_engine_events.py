"""ModelEngine.step_events: collision events and dock/undock transitions of each step.

The symbiosis scenario's first vehicle (id 4) is placed beside node 0 and commands ``dock = 0``
for a few ticks: the step it starts transferring energy gives one ``dock`` event, the step it
stops one ``undock``, and the ticks between give none.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from shoal.scenarios import load
from shoal.world.actions import ActionFields, Actions
from shoal.world.runtime.engine import ModelEngine

VEHICLE, NODE = 4, 0


def _engine_with_vehicle_beside_node() -> ModelEngine:
    engine = ModelEngine(load("symbiosis"))
    b = engine.state.bodies
    pos = np.array(b.agent_pos, copy=True)
    pos[VEHICLE] = pos[NODE] + np.array([0.9, 0.0, 0.0])  # surfaces 0.25 m apart (range 1 m)
    bodies = dataclasses.replace(b, agent_pos=pos, agent_vel=np.zeros_like(b.agent_vel))
    engine.state = dataclasses.replace(engine.state, bodies=bodies)
    return engine


def _step(engine: ModelEngine, dock: int) -> list[dict]:
    n = engine.n_agents
    engine.step(Actions.from_fields(n, {VEHICLE: ActionFields(dock=dock)}))
    return [e for e in engine.step_events() if e["type"] != "collision"]


def test_dock_and_undock_are_reported_once_each() -> None:
    engine = _engine_with_vehicle_beside_node()
    node_before = float(engine.state.bodies.agent_battery[NODE])
    assert _step(engine, NODE) == [{"type": "dock", "id": VEHICLE, "node": NODE}]
    for _ in range(5):
        assert _step(engine, NODE) == []  # still docked: no new event
    assert float(engine.state.bodies.agent_battery[NODE]) > node_before  # energy went across
    assert _step(engine, -1) == [{"type": "undock", "id": VEHICLE, "node": NODE}]
    assert _step(engine, -1) == []


def test_a_vehicle_that_dies_while_docked_undocks() -> None:
    engine = _engine_with_vehicle_beside_node()
    assert _step(engine, NODE) == [{"type": "dock", "id": VEHICLE, "node": NODE}]
    engine.set_alive([VEHICLE], False)
    assert _step(engine, NODE) == [{"type": "undock", "id": VEHICLE, "node": NODE}]


def test_no_docking_no_events() -> None:
    engine = ModelEngine(load("symbiosis"))
    for _ in range(3):
        assert [e for e in _step(engine, -1)] == []
