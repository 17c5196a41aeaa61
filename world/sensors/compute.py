"""Compute every carried sensor for all agents at once: ``compute_sensors(model, state, rng)``.

Only the sensors that some alive agent's kind carries are computed (a sensor nobody carries
costs nothing and draws no noise). Sensors run in the order of the model's catalog (the
built-ins in :data:`~shoal.world.sensors.registry.SENSOR_NAMES` order, then the scenario's
own), each drawing its noise from the one passed generator, so a seed fixes every reading.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from shoal.world.sensors import frames, noise
from shoal.world.sensors.plan import plan_for
from shoal.world.sensors.readings import SensorReadings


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
    for sensor in plan.sensors:
        if sensor.name not in needed:
            continue
        values = sensor.compute(model, state, rng)
        if sensor.detections:
            signal_fields = values
        else:
            if values.keys() != plan.keys[sensor.name]:
                raise ValueError(f"sensor {sensor.name!r} returned the keys {sorted(values)}, "
                                 f"its description declares {sorted(plan.keys[sensor.name])}")
            fields.update(values)
    return SensorReadings(
        tick=int(state.tick),
        time=float(state.time),
        agent_kind=model.bodies.agent_kind,
        kind_suites=plan.suites,
        computed=needed,
        fields=fields,
        signal=signal_fields,
        layout=plan.layout,
    )


_WARM: set[str] = set()


def warm_up(sensors: Iterable[Any] | None = None) -> None:
    """Compile (or load from numba's cache) the kernels of ``sensors`` (default: the built-ins).

    The shared kernels (rotations, the noise finish), then each sensor's own ``warm_up``; once
    per sensor per process. Numba compiles a kernel the first time it is called with new
    argument types, which takes seconds; with ``cache=True`` later processes load the machine
    code from disk in milliseconds.
    """
    from shoal.world.sensors.registry import builtin

    if not _WARM:
        frames.warm_up()
        noise.warm_up()
        _WARM.add("")
    for sensor in builtin() if sensors is None else sensors:
        if sensor.name not in _WARM:
            sensor.warm_up()
            _WARM.add(sensor.name)
