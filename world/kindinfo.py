"""The physical parameters of an agent kind that a behaviour needs, for the join reply.

A behaviour written from protocol/SPEC.md alone cannot read the scenario file, yet it needs to
know what its commands mean: ``thrust`` is a fraction of the kind's ``thrust_max`` (N, body x,
y, z), fins turn at ``fin_gain · speed · yaw`` rad/s (positive yaw turns left, CCW from above),
speed is capped at ``speed_max``, and the sonar ranges belong to beams at fixed body directions.
:func:`kind_params` gathers these as plain values for ``join_reply.kind_params`` (SPEC §4.2).
"""

from __future__ import annotations

from typing import Any


def kind_params(kind: Any, sensors: Any) -> dict[str, Any]:
    """``kind``'s parameters (a ``KindSpec``) and those of the sensors it carries.

    A sensor's part is its description's ``join_params`` (a plugin may add its own).

    Units: kg, m, N, m/s, rad (``pitch_max``), J (``battery_capacity``, ``sonar_ping_energy``
    per ping), degrees (``sonar_beams``: ``[azimuth, elevation]`` per beam, in the order of
    ``sense.sonar``; ``sonar_steer_max``: the fan's ``[yaw, pitch]`` at ``sonar_steer`` ±1);
    ``skim_*`` / ``disperse_*`` (m³/s, m, m, W) only for a kind that carries that tool.
    """
    out: dict[str, Any] = {
        "mass": float(kind.mass), "radius": float(kind.radius), "mobile": bool(kind.mobile),
        "anchored": bool(kind.anchored), "thrust_max": [float(x) for x in kind.thrust_max],
        "speed_max": float(kind.speed_max), "fin_gain": float(kind.fin_gain),
        "pitch_max": float(kind.pitch_max), "emits_signal": bool(kind.emits_signal),
        "battery_capacity": float(kind.battery_capacity), "dock_range": float(kind.dock_range),
    }
    for tool in ("skim", "disperse"):  # the oil-response tools the kind carries
        if getattr(kind, f"{tool}_rate") > 0.0:
            out.update({f"{tool}_{what}": float(getattr(kind, f"{tool}_{what}"))
                        for what in ("rate", "radius", "depth", "power")})
    carried = set(kind.sensors)
    for sensor in sensors.catalog:  # each sensor says what its carriers need to know of it
        if sensor.name in carried and sensor.join_params is not None:
            out.update(sensor.join_params(sensors))
    return out
