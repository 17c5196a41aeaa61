"""Agent kinds: one ``[kinds.<name>]`` table of a scenario, parsed and checked.

A *kind* describes one type of agent: a mobile vehicle (an AUV with three body-axis thrusters
and two fins) or an anchored sensor node (no thrust; held on the seabed or moored on a tether).
:class:`KindSpec` parses and checks one such table, naming the file and key of a bad value;
:class:`shoal.world.bodies.BodyModel` spreads the kinds over the agents.

Units: kilograms, metres, seconds, newtons, watts, joules; angles in radians.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from shoal.errors import ScenarioError

#: Reference sea-water density (kg/m³) used to turn a ``buoyancy`` fraction into a volume.
REFERENCE_DENSITY = 1025.0

_FLOAT_KEYS: dict[str, str] = {
    "mass": "> 0",
    "radius": "> 0",
    "volume": "> 0",
    "buoyancy": "",
    "drag_coefficient": ">= 0",
    "drag_area": ">= 0",
    "added_mass": ">= 0",
    "speed_max": "> 0",
    "fin_gain": ">= 0",
    "pitch_max": "",
    "battery_capacity": ">= 0",
    "battery_initial": ">= 0",
    "drain_coefficient": ">= 0",
    "thrust_power_speed": ">= 0",
    "hotel_power": ">= 0",
    "emit_power": ">= 0",
    "dock_range": ">= 0",
    "dock_rate": ">= 0",
    "dock_efficiency": "> 0",
    "tether_length": ">= 0",
    **{f"{tool}_{what}": ">= 0" for tool in ("skim", "disperse")  # the oil-response tools:
       for what in ("rate", "radius", "depth", "power")},     # m³/s, m, m, W
}
"""The numeric keys of a kind and their bound (``""``: a range of its own, checked by name)."""
_BOOL_KEYS = ("mobile", "anchored", "emits_signal")
_KNOWN_KEYS = frozenset((*_FLOAT_KEYS, *_BOOL_KEYS, "thrust_max", "sensors"))


@dataclass(frozen=True)
class KindSpec:
    """One agent kind. Defaults describe a small, slightly positively buoyant AUV.

    ``mobile`` defaults to ``not anchored`` and ``thrust_max`` to (40, 20, 20) N for mobile
    kinds, zero otherwise. ``volume`` is the displaced volume (m³) for buoyancy; when the
    scenario gives ``buoyancy`` instead (net buoyancy as a fraction of weight at 1025 kg/m³),
    the volume is ``mass * (1 + buoyancy) / 1025`` (default ``buoyancy`` 0.01).
    ``drag_area`` defaults to the sphere's frontal area ``pi * radius**2``, ``battery_initial``
    to ``battery_capacity`` (a full charge). ``tether_length`` only matters for anchored kinds:
    0 holds the node at its position, > 0 moors it with a slack line of that length to an
    anchor point. ``skim_*`` and ``disperse_*`` describe the oil-response tools
    (:mod:`shoal.world.slick.response`): a kind carries a skimmer when ``skim_rate`` > 0
    (m³/s), a dispersant sprayer when ``disperse_rate`` > 0. See docs/physics.md for every key.
    """

    name: str
    mobile: bool | None = None
    anchored: bool = False
    mass: float = 20.0
    radius: float = 0.3
    volume: float | None = None
    drag_coefficient: float = 0.5
    drag_area: float | None = None
    added_mass: float = 0.5
    thrust_max: tuple[float, float, float] | None = None
    speed_max: float = 2.0
    fin_gain: float = 0.5
    pitch_max: float = math.radians(60.0)
    battery_capacity: float = 360_000.0
    battery_initial: float | None = None
    drain_coefficient: float = 2.0
    thrust_power_speed: float = 0.5
    hotel_power: float = 5.0
    emit_power: float = 1.0
    emits_signal: bool = False
    dock_range: float = 1.0
    dock_rate: float = 100.0
    dock_efficiency: float = 1.0
    tether_length: float = 0.0
    skim_rate: float = 0.0
    skim_radius: float = 1.0
    skim_depth: float = 1.0
    skim_power: float = 20.0
    disperse_rate: float = 0.0
    disperse_radius: float = 2.0
    disperse_depth: float = 1.0
    disperse_power: float = 10.0
    sensors: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.mobile is None:
            object.__setattr__(self, "mobile", not self.anchored)
        if self.mobile and self.anchored:
            raise ValueError(f"kind {self.name!r} cannot be both mobile and anchored")
        if self.thrust_max is None:
            thrust = (40.0, 20.0, 20.0) if self.mobile else (0.0, 0.0, 0.0)
            object.__setattr__(self, "thrust_max", thrust)
        if self.volume is None:
            object.__setattr__(self, "volume", self.mass * 1.01 / REFERENCE_DENSITY)
        if self.drag_area is None:
            object.__setattr__(self, "drag_area", math.pi * self.radius**2)
        if self.battery_initial is None:
            object.__setattr__(self, "battery_initial", self.battery_capacity)

    @classmethod
    def from_config(cls, name: str, table: Mapping, *, where: str) -> KindSpec:
        """Parse one ``[kinds.<name>]`` table; ``where`` is e.g. ``"x.toml: kinds.auv"``."""
        if not isinstance(table, Mapping):
            raise ScenarioError(where, f"expected a table, got {type(table).__name__}")
        unknown = sorted(set(table) - _KNOWN_KEYS)
        if unknown:
            raise ScenarioError(
                f"{where}.{unknown[0]}",
                f"unknown key; known keys are {', '.join(sorted(_KNOWN_KEYS))}",
            )
        values: dict = {"name": str(name)}
        for key in _BOOL_KEYS:
            if key in table:
                if not isinstance(table[key], bool):
                    raise ScenarioError(
                        f"{where}.{key}", f"expected true or false, got {table[key]!r}"
                    )
                values[key] = table[key]
        for key in _FLOAT_KEYS:
            if key in table:
                values[key] = _number(table[key], f"{where}.{key}")
        anchored = values.get("anchored", False)
        mobile = values.setdefault("mobile", not anchored)
        if mobile and anchored:
            raise ScenarioError(f"{where}.mobile", "a kind cannot be both mobile and anchored")
        if "thrust_max" in table:
            values["thrust_max"] = _thrust(table["thrust_max"], f"{where}.thrust_max")
        if "sensors" in table:
            values["sensors"] = _names(table["sensors"], f"{where}.sensors")
        _check_ranges(values, where)
        mass = values.get("mass", cls.mass)
        if "volume" in values and "buoyancy" in values:
            raise ScenarioError(f"{where}.buoyancy", "give either volume or buoyancy, not both")
        buoyancy = values.pop("buoyancy", 0.01)
        values.setdefault("volume", mass * (1.0 + buoyancy) / REFERENCE_DENSITY)
        capacity = values.get("battery_capacity", cls.battery_capacity)
        initial = values.get("battery_initial", capacity)
        if initial > capacity:
            raise ScenarioError(
                f"{where}.battery_initial", f"expected at most battery_capacity ({capacity} J)"
            )
        return cls(**values)


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(where, f"expected a finite number, got {value!r}")
    return float(value)


def _thrust(value: object, where: str) -> tuple[float, float, float]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        values = [value] * 3
    elif isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 3:
        values = list(value)
    else:
        raise ScenarioError(where, f"expected a number or [x, y, z] newtons, got {value!r}")
    out = tuple(_number(v, where) for v in values)
    if min(out) < 0:
        raise ScenarioError(where, f"expected non-negative forces, got {value!r}")
    return out  # type: ignore[return-value]


def _names(value: object, where: str) -> tuple[str, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ScenarioError(where, f"expected a list of sensor names, got {value!r}")
    if not all(isinstance(v, str) for v in value):
        raise ScenarioError(where, f"expected sensor names as strings, got {value!r}")
    return tuple(value)


def _check_ranges(values: Mapping, where: str) -> None:
    for key, bound in _FLOAT_KEYS.items():
        if key in values and bound == "> 0" and values[key] <= 0:
            raise ScenarioError(f"{where}.{key}", f"expected a positive number, got {values[key]}")
    for key, bound in _FLOAT_KEYS.items():
        if key in values and bound == ">= 0" and values[key] < 0:
            raise ScenarioError(f"{where}.{key}", f"expected a number >= 0, got {values[key]}")
    if "buoyancy" in values and values["buoyancy"] <= -1:
        raise ScenarioError(f"{where}.buoyancy", "expected a fraction > -1")
    if "dock_efficiency" in values and values["dock_efficiency"] > 1:
        raise ScenarioError(f"{where}.dock_efficiency", "expected a fraction in (0, 1]")
    if "pitch_max" in values and not 0 <= values["pitch_max"] <= math.pi / 2:
        raise ScenarioError(f"{where}.pitch_max", "expected radians in [0, pi/2]")
