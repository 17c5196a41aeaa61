"""Sensors: what each agent perceives of the world, computed for all agents at once.

Every sensor is a pure vectorised function of the model, the state and an explicitly passed
``numpy.random.Generator``, with its own configurable noise (``[sensors.<name>]`` tables).
Kinds declare which sensors they carry (``[kinds.<name>] sensors = [...]``) and
:func:`compute_sensors` computes only those some alive agent carries. Families: the water
column and contaminants (``environment``), the body's own motion (``motion``), ``sonar`` and
``signal``. Sonar, signal, noise and rotations run in numba kernels; :func:`warm_up` compiles
(or loads) them before the first tick. Reading keys, units and frames: docs/sensors.md.
"""

from shoal.world.sensors.compute import (
    SENSOR_FUNCTIONS,
    carried_sensors,
    compute_sensors,
    kind_suites,
)
from shoal.world.sensors.config import (
    DEFAULT_NOISE,
    SENSOR_NAMES,
    SensorModel,
    SignalSpec,
    SonarSpec,
)
from shoal.world.sensors.frames import body_to_world, compass_bearing_deg, world_to_body
from shoal.world.sensors.noise import NoiseSpec
from shoal.world.sensors.readings import READING_KEYS, SensorReadings
from shoal.world.sensors.warmup import warm_up

__all__ = [
    "DEFAULT_NOISE",
    "READING_KEYS",
    "SENSOR_FUNCTIONS",
    "SENSOR_NAMES",
    "NoiseSpec",
    "SensorModel",
    "SensorReadings",
    "SignalSpec",
    "SonarSpec",
    "body_to_world",
    "carried_sensors",
    "compass_bearing_deg",
    "compute_sensors",
    "kind_suites",
    "warm_up",
    "world_to_body",
]
