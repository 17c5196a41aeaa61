"""Small geometry for behaviours: body/world frames, depth from pressure, range from a signal.

Plain ``math`` on 3-tuples (a behaviour handles one agent's few vectors per tick; numpy's call
overhead would dominate). Frames follow docs/sensors.md: the body frame is x forward, y left,
z up; ``world = Rz(heading) · Ry(-pitch) · body`` with heading (yaw) CCW from east and pitch
nose-up positive; the compass reads degrees clockwise from north, so
``heading = radians(90 - bearing)``.
"""

from __future__ import annotations

import math

Vec = tuple[float, float, float]

DBAR_PER_METRE = 1.0058
"""Sea pressure per metre of depth near the surface (TEOS-10: 100.58 dbar at 100 m, lat 0)."""


def heading_from_compass(bearing_deg: float) -> float:
    """Yaw in radians, CCW from east, from a compass bearing (degrees clockwise from north)."""
    return math.radians(90.0 - bearing_deg)


def depth_from_pressure(pressure_dbar: float) -> float:
    """Depth below the surface in metres from sea pressure in dbar (good to ~0.1 % above 1 km)."""
    return pressure_dbar / DBAR_PER_METRE


def body_to_world(v: Vec, heading: float, pitch: float = 0.0) -> Vec:
    """Rotate a body-frame vector into the world frame."""
    x, y, z = v
    cp, sp = math.cos(pitch), math.sin(pitch)
    x1, z1 = cp * x - sp * z, sp * x + cp * z  # Ry(-pitch)
    ch, sh = math.cos(heading), math.sin(heading)
    return (ch * x1 - sh * y, sh * x1 + ch * y, z1)


def world_to_body(v: Vec, heading: float, pitch: float = 0.0) -> Vec:
    """Rotate a world-frame vector into the body frame (the inverse of :func:`body_to_world`)."""
    x, y, z = v
    ch, sh = math.cos(heading), math.sin(heading)
    x1, y1 = ch * x + sh * y, -sh * x + ch * y
    cp, sp = math.cos(pitch), math.sin(pitch)
    return (cp * x1 + sp * z, y1, -sp * x1 + cp * z)


def norm(v: Vec) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def unit(v: Vec) -> Vec:
    """``v`` scaled to length 1 (the zero vector stays zero)."""
    n = norm(v)
    if n == 0.0:
        return (0.0, 0.0, 0.0)
    return (v[0] / n, v[1] / n, v[2] / n)


def scale(v: Vec, k: float) -> Vec:
    return (v[0] * k, v[1] * k, v[2] * k)


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def reject(v: Vec, d: Vec) -> Vec:
    """The part of ``v`` orthogonal to the unit vector ``d``."""
    k = dot(v, d)
    return (v[0] - k * d[0], v[1] - k * d[1], v[2] - k * d[2])


RANGING_PARAMS: dict[str, float] = {"source_level": 170.0, "spreading": 20.0, "absorption": 1.0}
"""The params of a behaviour that ranges an emitter by :func:`range_from_level`, with defaults."""


def range_from_level(level_db: float, source_level: float = RANGING_PARAMS["source_level"],
                     spreading: float = RANGING_PARAMS["spreading"],
                     absorption: float = RANGING_PARAMS["absorption"]) -> float:
    """Distance in metres at which an emitter of ``source_level`` is received at ``level_db``.

    Inverts the received level ``L = SL - spreading·log10(d) - absorption·d/1000`` (dB, d in m,
    absorption in dB/km) of docs/sensors.md by fixed-point iteration (absorption is a small
    correction at these ranges: the iteration contracts by ``d·ln10·absorption/(1000·spreading)``,
    0.1 at 900 m, so a few steps reach 1e-9). Levels at or above the source level read as 1 m,
    the model's minimum.
    """
    if spreading <= 0.0:
        raise ValueError("spreading must be positive to estimate a range from a level")
    loss = source_level - level_db
    if loss <= 0.0:
        return 1.0
    d = 10.0 ** (loss / spreading)
    for _ in range(30):
        previous = d
        d = 10.0 ** ((loss - absorption * d / 1000.0) / spreading)
        if abs(d - previous) <= 1e-9 * d:
            break
    return max(d, 1.0)
