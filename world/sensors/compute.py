"""Compute every carried sensor for all agents at once: ``compute_sensors(model, state, rng)``.

Only the sensors that some alive agent's kind carries are computed (a sensor nobody carries
costs nothing and draws no noise). Sensors run in the fixed order of
:data:`~shoal.world.sensors.config.SENSOR_NAMES`, each drawing its noise from the one passed
generator, so a seed fixes every reading.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from shoal.world.sensors import environment, motion
from shoal.world.sensors.config import SENSOR_NAMES
from shoal.world.sensors.plan import plan_for
from shoal.world.sensors.readings import SensorReadings
from shoal.world.sensors.signal import signal
from shoal.world.sensors.sonar import sonar

SensorFunction = Callable[[Any, Any, np.random.Generator], dict[str, np.ndarray]]

SENSOR_FUNCTIONS: dict[str, SensorFunction] = {
    "chemical": environment.chemical,
    "slick": environment.slick,
    "temperature": environment.temperature,
    "pressure": environment.pressure,
    "conductance": environment.conductance,
    "flow": motion.flow,
    "battery": motion.battery,
    "accelerometer": motion.accelerometer,
    "compass": motion.compass,
    "collision": motion.collision,
    "sonar": sonar,
    "signal": signal,
}
"""Each sensor's pure function ``f(model, state, rng) -> {reading key: array}``."""


def kind_suites(model: Any) -> tuple[frozenset[str], ...]:
    """The sensors each kind of ``model.bodies.kinds`` carries, by kind index."""
    return plan_for(model.sensors, model.bodies).suites


def carried_sensors(model: Any, state: Any) -> frozenset[str]:
    """The sensors some alive agent carries this tick."""
    return plan_for(model.sensors, model.bodies).carried_now(state.bodies.agent_alive)


def compute_sensors(model: Any, state: Any, rng: np.random.Generator) -> SensorReadings:
    """The readings of every carried sensor for all N agents (see :class:`SensorReadings`)."""
    plan = plan_for(model.sensors, model.bodies)
    needed = plan.carried_now(state.bodies.agent_alive)
    fields: dict[str, np.ndarray] = {}
    signal_fields: dict[str, np.ndarray] = {}
    for name in plan.order if needed is plan.carried else SENSOR_NAMES:
        if name not in needed:
            continue
        values = SENSOR_FUNCTIONS[name](model, state, rng)
        if name == "signal":
            signal_fields = values
        else:
            fields.update(values)
    return SensorReadings(
        tick=int(state.tick),
        time=float(state.time),
        agent_kind=model.bodies.agent_kind,
        kind_suites=plan.suites,
        computed=needed,
        fields=fields,
        signal=signal_fields,
    )
