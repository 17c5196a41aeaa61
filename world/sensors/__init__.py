"""Sensors: what each agent perceives of the world, computed for all agents at once.

Every sensor is one module exporting one :class:`Sensor` description (the keys it writes with
their wire types, its default noise, its options, a pure vectorised computation over the model,
the state and an explicitly passed ``numpy.random.Generator``, and the warm-up of its kernels).
:mod:`~shoal.world.sensors.registry` names the built-ins; a scenario adds its own with
``[sensors.<name>] use = "module:attr"``. Kinds declare which sensors they carry
(``[kinds.<name>] sensors = [...]``) and :func:`compute_sensors` computes only those some alive
agent carries. Sonar, signal, noise and rotations run in numba kernels; :func:`warm_up`
compiles (or loads) them before the first tick. The package has no networking: the sense
message is written by the world's runtime. Reading keys, units and frames: docs/sensors.md.
"""

from shoal.world.sensors.compute import carried_sensors, compute_sensors, kind_suites, warm_up
from shoal.world.sensors.config import SensorModel, default_noise
from shoal.world.sensors.frames import body_to_world, compass_bearing_deg, world_to_body
from shoal.world.sensors.noise import NoiseSpec, read_bool, read_float
from shoal.world.sensors.readings import SensorReadings
from shoal.world.sensors.registry import REGISTRY, SENSOR_NAMES, builtin, reading_keys
from shoal.world.sensors.sensor import (
    SenseKey,
    Sensor,
    at_bodies,
    depth_profile,
    one_key,
    one_option,
)
from shoal.world.sensors.signal import SignalSpec
from shoal.world.sensors.sonar import SonarSpec

DEFAULT_NOISE = default_noise()
"""Each built-in sensor's default noise, by name (the signal's is part of its options)."""
READING_KEYS: dict[str, tuple[str, ...]] = reading_keys(builtin())
"""The keys each built-in sensor contributes to an agent's dict (docs/sensors.md has units)."""

__all__ = [
    "DEFAULT_NOISE",
    "READING_KEYS",
    "REGISTRY",
    "SENSOR_NAMES",
    "NoiseSpec",
    "SenseKey",
    "Sensor",
    "SensorModel",
    "SensorReadings",
    "SignalSpec",
    "SonarSpec",
    "at_bodies",
    "body_to_world",
    "carried_sensors",
    "compass_bearing_deg",
    "compute_sensors",
    "depth_profile",
    "kind_suites",
    "one_key",
    "one_option",
    "read_bool",
    "read_float",
    "warm_up",
    "world_to_body",
]
