"""The built-in sensors and the keys each writes into ``sense.sensors``, with their wire types.

Generated from the sensor registry (``shoal.world.sensors.registry``: each sensor module's
``Sensor`` description) by ``python -m shoal.world.sensors.keys_gen``; a test fails when
this file is stale. It is written out rather than imported so that the protocol, and every agent
that decodes a sense, needs none of the world's numerical code. Sensors named by a scenario's
``use`` are not listed: their keys are unknown sensor keys to a reader (SPEC §4.3).
"""

SENSORS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("chemical", (("chemical", "float|nil"),)),
    ("slick", (("slick", "float|nil"),)),
    ("temperature", (("temperature", "float|nil"),)),
    ("pressure", (("pressure", "float|nil"),)),
    ("conductance", (("conductance", "float|nil"),)),
    ("flow", (("flow", "[float; 3]|nil"),)),
    ("dvl", (("dvl", "[float; 3]|nil"),)),
    ("battery", (("battery", "float|nil"), ("battery_j", "float|nil"),)),
    ("accelerometer", (("accelerometer", "[float; 3]|nil"),)),
    ("compass", (("compass", "float|nil"), ("compass_pitch", "float|nil"),)),
    ("collision", (("collision", "bool|nil"), ("collision_normal", "[float; 3]|nil"),)),
    ("sonar", (("sonar", "[float] (≤ 1024)"),)),
    ("dissolved", (("dissolved", "float|nil"),)),
    ("signal", (
        ("signal_id", "[int] (≤ 4096)"),
        ("signal_dir", "[[float; 3]]"),
        ("signal_strength", "[float]"),
    )),
)
