"""The sensors a scenario may name: the built-ins as ``"module:attr"`` entries, and ``use``.

:data:`REGISTRY` names each built-in sensor's :class:`~shoal.world.sensors.sensor.Sensor`
(as metrics, behaviours and channel media are named), in the fixed order in which sensors are
computed and draw their noise; modules are imported when the suite is first built. A scenario
adds its own sensor with ``[sensors.<name>] use = "module:attr"`` (the module must be
importable: installed, or on ``PYTHONPATH``); the scenario's sensors are the built-ins, then
those it names with ``use``, in the scenario's order. Nothing here is written per sensor: the
names, reading keys and default noise below are read from the descriptions.

``python -m shoal.world.sensors.keys_gen`` writes the built-ins' keys and wire types into
``protocol/sense_keys.py``, the protocol's copy.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from typing import Any

from shoal.errors import ScenarioError
from shoal.plugins import load_attr
from shoal.world.sensors.sensor import ROW_TYPES, Sensor

REGISTRY: dict[str, str] = {
    "chemical": "shoal.world.sensors.chemical:SENSOR",
    "slick": "shoal.world.sensors.slick:SENSOR",
    "temperature": "shoal.world.sensors.temperature:SENSOR",
    "pressure": "shoal.world.sensors.pressure:SENSOR",
    "conductance": "shoal.world.sensors.conductance:SENSOR",
    "flow": "shoal.world.sensors.flow:SENSOR",
    "dvl": "shoal.world.sensors.dvl:SENSOR",
    "battery": "shoal.world.sensors.battery:SENSOR",
    "accelerometer": "shoal.world.sensors.accelerometer:SENSOR",
    "compass": "shoal.world.sensors.compass:SENSOR",
    "collision": "shoal.world.sensors.collision:SENSOR",
    "sonar": "shoal.world.sensors.sonar:SENSOR",
    "dissolved": "shoal.world.sensors.dissolved:SENSOR",
    "signal": "shoal.world.sensors.signal:SENSOR",
}
"""The built-in sensors by name, in the order they are computed."""

SENSOR_NAMES: tuple[str, ...] = tuple(REGISTRY)
"""Every built-in sensor, in the fixed order in which they are computed (and draw their noise)."""


def resolve(name: str, spec: str, *, where: str) -> Sensor:
    """The :class:`Sensor` that ``spec`` (``"module:attr"``) names; it must be called ``name``."""
    sensor = load_attr(spec, where=where, what="a Sensor")
    if not isinstance(sensor, Sensor):
        raise ScenarioError(where, f"{spec!r} is not a shoal.world.sensors.Sensor "
                            f"(got {type(sensor).__name__})")
    if sensor.name != name:
        raise ScenarioError(where, f"{spec!r} describes the sensor {sensor.name!r}, not "
                            f"{name!r}: name its table [sensors.{sensor.name}]")
    return sensor


@cache
def builtin() -> tuple[Sensor, ...]:
    """The built-in sensors' descriptions, in :data:`SENSOR_NAMES` order."""
    return tuple(resolve(name, spec, where=f"shoal.world.sensors.registry: {name}")
                 for name, spec in REGISTRY.items())


def catalog(table: Mapping[str, Any], *, where: str) -> tuple[Sensor, ...]:
    """The built-ins, then the sensors ``table`` (``[sensors]``) names with ``use``.

    ``where`` names the table, e.g. ``"scenarios/x.toml: sensors"``; a bad ``use`` is an
    error naming ``where.<name>.use``. A built-in cannot be replaced.
    """
    found = list(builtin())
    for name, sub in table.items():
        if isinstance(sub, Mapping) and "use" in sub:
            here = f"{where}.{name}.use"
            if name in REGISTRY:
                raise ScenarioError(here, f"{name!r} is a built-in sensor; give your sensor "
                                    "its own name")
            found.append(_checked(resolve(name, sub["use"], where=here), found, here))
    return tuple(found)


def _checked(sensor: Sensor, before: list[Sensor], where: str) -> Sensor:
    """``sensor``, if its keys are new and each one reading per agent (SPEC §4.3)."""
    taken = {key: s.name for s in before for key in s.key_names}
    for key in sensor.keys:
        if key.name in taken:
            raise ScenarioError(where, f"sensor {sensor.name!r} writes the key {key.name!r}, "
                                f"which the sensor {taken[key.name]!r} writes")
        if key.wire not in ROW_TYPES or sensor.detections:
            raise ScenarioError(where, f"sensor {sensor.name!r}: key {key.name!r} has the "
                                f"type {key.wire!r}; a scenario's sensor writes one reading "
                                f"per agent: {', '.join(ROW_TYPES)}")
    return sensor


def uses(table: Mapping[str, Any], carried: Any = None) -> dict[str, str]:
    """The sensors of a ``[sensors]`` table as ``name -> "module:attr"``, importing nothing.

    The built-ins' entries, then each ``use`` of the table; with ``carried`` (names), only
    those: what a run log records of a run's sensors.
    """
    out = dict(REGISTRY)
    for name, sub in table.items():
        if isinstance(sub, Mapping) and isinstance(sub.get("use"), str):
            out[name] = sub["use"]
    if carried is not None:
        wanted = set(carried)
        out = {name: spec for name, spec in out.items() if name in wanted}
    return out


def reading_keys(sensors: tuple[Sensor, ...]) -> dict[str, tuple[str, ...]]:
    """Each sensor's keys in an agent's reading, in computing order."""
    return {s.name: s.key_names for s in sensors}
