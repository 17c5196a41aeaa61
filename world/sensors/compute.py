"""Compute every carried sensor for all agents at once: ``compute_sensors(model, state, rng)``.

Only the sensors that some alive agent's kind carries are computed (a sensor nobody carries
costs nothing and draws no noise). Sensors run in the order of the model's catalog (the
built-ins in :data:`~shoal.world.sensors.registry.SENSOR_NAMES` order, then the scenario's
own), each drawing its noise from the one passed generator, so a seed fixes every reading.
A sensor with a ``launch`` (the sonar) is started before all of them, its draw-free kernels
running in the helper lane while the others compute, and finished at its place in the order;
when a sensor ahead of it fails, it is finished all the same (with a generator of its own), so
it lets go of what it holds (the sonar's kept candidates).
"""

from __future__ import annotations

import contextlib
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
    launched = {s.name: s.launch(model, state) for s in plan.sensors
                if s.launch is not None and s.name in needed}
    try:
        for sensor in plan.sensors:
            if sensor.name not in needed:
                continue
            finish = launched.pop(sensor.name, None)
            values = finish(rng) if finish is not None else sensor.compute(model, state, rng)
            if sensor.detections:
                signal_fields = values
            else:
                if sensor.name in plan.foreign:
                    _check(sensor, values, model.num_agents)
                fields.update(values)
    finally:
        for finish in launched.values():  # another sensor failed first: let these let go
            with contextlib.suppress(Exception):
                finish(np.random.default_rng(0))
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


def _check(sensor: Any, values: Any, n: int) -> None:
    """A scenario's own sensor returned its declared keys as arrays of their wire types.

    Over the N agents, finite or NaN (a lost reading): what the sense writer can put on the
    wire without a check of its own.
    """
    from shoal.world.sensors.sensor import ROW_TYPES

    where = f"sensor {sensor.name!r}"
    keys = {k.name: k.wire for k in sensor.keys}
    if not isinstance(values, dict) or values.keys() != keys.keys():
        got = sorted(values) if isinstance(values, dict) else type(values).__name__
        raise ValueError(f"{where} returned {got}; its description declares {sorted(keys)}")
    for key, array in values.items():
        kind, tail = ROW_TYPES[keys[key]]
        ok = (isinstance(array, np.ndarray) and array.dtype.kind == kind
              and array.shape[:1] == (n,) and len(array.shape) == 1 + len(tail)
              and all(t is None or t == d for t, d in zip(tail, array.shape[1:], strict=True)))
        if not ok:
            raise ValueError(f"{where}: {key!r} ({keys[key]}) must be a "
                             f"{'bool' if kind == 'b' else 'float'} array of shape "
                             f"{(n, *tail)}, got {getattr(array, 'dtype', type(array).__name__)}"
                             f" {getattr(array, 'shape', '')}")
        if kind == "f" and np.isinf(array).any():
            raise ValueError(f"{where}: {key!r} holds an infinite value (NaN is a lost reading)")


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
