"""The sensor model: which sensors each kind carries, every sensor's noise and options.

Read from the scenario's ``[sensors.<name>]`` tables (every table and key optional; defaults are
realistic for small AUVs and moored nodes) plus each ``[kinds.<name>] sensors = [...]`` list.
Which tables and keys exist is read from the sensors' descriptions
(:mod:`~shoal.world.sensors.registry`), including the sensors a scenario names with ``use``.
Units of every key are the reading's own (see docs/sensors.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from functools import cache
from typing import Any, Protocol

import numpy as np

from shoal.errors import ScenarioError
from shoal.world.sensors import registry
from shoal.world.sensors.noise import NoiseSpec, check_finite
from shoal.world.sensors.sensor import Sensor
from shoal.world.sensors.signal import SignalSpec
from shoal.world.sensors.sonar import SonarSpec


@cache
def default_noise() -> dict[str, NoiseSpec]:
    """Each built-in sensor's default noise (the signal's noise is part of its options)."""
    return {s.name: s.noise for s in registry.builtin() if s.noise is not None}


class KindLike(Protocol):
    """What the sensor model needs of a kind (``shoal.world.bodies.KindSpec``)."""

    name: str
    sensors: tuple[str, ...]


@dataclass(frozen=True)
class SensorModel:
    """Per-kind sensor suites and every sensor's configuration (constant for a run).

    The built-ins' options are fields (the names ``ctl set`` takes: ``sensors.chemical_radius``,
    ``sensors.sonar.max_range``, ...); a sensor named by ``use`` keeps its parsed options in
    ``options[name]``. ``catalog`` is every sensor of the run, in computing order.
    """

    suites: Mapping[str, frozenset[str]] = field(default_factory=dict)
    noise: Mapping[str, NoiseSpec] = field(default_factory=lambda: dict(default_noise()))
    chemical_radius: float = 1.0
    slick_depth: float = 0.5
    include_gravity: bool = True
    sonar: SonarSpec = SonarSpec()
    signal: SignalSpec = SignalSpec()
    catalog: tuple[Sensor, ...] = field(default_factory=registry.builtin)
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_finite(self, ("chemical_radius", "slick_depth"))
        if self.chemical_radius <= 0 or self.slick_depth < 0:
            raise ValueError(f"sensors need chemical_radius > 0 and slick_depth >= 0, got "
                             f"{self.chemical_radius}, {self.slick_depth}")
        if not isinstance(self.include_gravity, bool):
            raise ValueError(f"include_gravity must be a bool, got {self.include_gravity!r}")

    @property
    def names(self) -> tuple[str, ...]:
        """Every sensor of the run, in the order they are computed (and draw their noise)."""
        return tuple(s.name for s in self.catalog)

    def suite(self, kind_name: str) -> frozenset[str]:
        """The sensors a kind carries (empty for a kind not declared)."""
        return self.suites.get(kind_name, frozenset())

    def carriers(self, model: Any, state: Any, name: str) -> np.ndarray:
        """``(N,)`` bool: the alive agents whose kind carries sensor ``name`` (read-only)."""
        from shoal.world.sensors.plan import plan_for

        return plan_for(self, model.bodies).carriers(name, state.bodies.agent_alive)

    def without_noise(self) -> SensorModel:
        """The same model with every noise source off (detection probability stays)."""
        signal = replace(self.signal, strength_sigma=0.0, strength_resolution=0.0,
                         angle_sigma=0.0, angle_sigma_per_m=0.0)
        return replace(self, noise={n: NoiseSpec.off() for n in self.noise}, signal=signal)

    @classmethod
    def from_config(
        cls, table: Mapping[str, Any], kinds: Iterable[KindLike] | Mapping[str, KindLike],
        *, where: str,
    ) -> SensorModel:
        """Build from the ``[sensors]`` table and the scenario's kinds.

        ``where`` names the table, e.g. ``"scenarios/x.toml: sensors"``; errors name the key.
        """
        if not isinstance(table, Mapping):
            raise ScenarioError(where, f"expected a table of sensor tables, got {table!r}")
        for name in table:
            if not isinstance(table[name], Mapping):
                raise ScenarioError(f"{where}.{name}", f"expected a table, got {table[name]!r}")
        catalog = registry.catalog(table, where=where)
        names = tuple(s.name for s in catalog)
        for name in table:
            if name not in names:
                raise ScenarioError(f"{where}.{name}", _unknown(name, names, "sensor") +
                                    "; a sensor of your own needs use = \"module:attr\"")
        noise: dict[str, NoiseSpec] = {}
        fields: dict[str, Any] = {}
        options: dict[str, Any] = {}
        for sensor in catalog:
            here = f"{where}.{sensor.name}"
            sub = {k: v for k, v in table.get(sensor.name, {}).items() if k != "use"}
            for key in sub:
                if key not in sensor.table_keys:
                    raise ScenarioError(f"{here}.{key}", _unknown(key, sensor.table_keys, "key"))
            if sensor.noise is not None:
                noise[sensor.name] = NoiseSpec.from_config(sub, sensor.noise, where=here)
            parsed = sensor.parse(sub, here)
            if sensor.model_fields:
                fields.update(parsed)
            elif parsed is not None:
                options[sensor.name] = parsed
        return cls(suites=_suites(kinds, where, names), noise=noise, catalog=catalog,
                   options=options, **fields)


def _unknown(name: str, valid: Iterable[str], what: str) -> str:
    return f"unknown {what} {name!r}; valid: {', '.join(valid)}"


def _suites(kinds: Iterable[KindLike] | Mapping[str, KindLike], where: str,
            valid: tuple[str, ...]) -> dict:
    items = kinds.values() if isinstance(kinds, Mapping) else kinds
    prefix = where.rsplit(": ", 1)[0] + ": " if ": " in where else ""
    suites: dict[str, frozenset[str]] = {}
    for kind in items:
        names = tuple(getattr(kind, "sensors", ()) or ())
        for i, name in enumerate(names):
            if name not in valid:
                raise ScenarioError(f"{prefix}kinds.{kind.name}.sensors[{i}]",
                                    _unknown(name, valid, "sensor"))
        suites[kind.name] = frozenset(names)
    return suites
