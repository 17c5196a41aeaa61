"""What a sensor is to the world: one :class:`Sensor` description per sensor module.

A sensor module (built in, under ``shoal.world.sensors``, or a researcher's own, named by a
scenario's ``[sensors.<name>] use = "module:attr"``) exports one :class:`Sensor`. Everything
else about sensors is derived from these descriptions: which names a kind may carry, the order
in which sensors are computed and draw their noise, the keys of each agent's reading and their
wire types, the default noise, the conformance checker's example readings, the warm-up of the
compiled kernels. So a new sensor is one module plus one scenario line (docs/sensors.md,
"Adding a sensor").
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.protocol.schema import SENSE_WIRE_TYPES
from shoal.world.sensors.noise import NOISE_KEYS, NoiseSpec, read_float

Compute = Callable[[Any, Any, np.random.Generator], dict[str, np.ndarray]]
Launch = Callable[[Any, Any], Callable[[np.random.Generator], dict[str, np.ndarray]]]


@dataclass(frozen=True)
class SenseKey:
    """One key a sensor writes into ``sense.sensors``: its wire type, unit and meaning.

    ``wire`` is one of :data:`shoal.protocol.schema.SENSE_WIRE_TYPES` (the types of SPEC
    §4.3). The array :attr:`Sensor.compute` returns for the key fixes how it is written:
    float64 ``(N,)`` for ``float|nil``, ``(N, 3)`` for ``[float; 3]|nil``, ``(N, B)`` for a
    list, bool ``(N,)`` for ``bool|nil``; a NaN in a row is a reading lost to dropout (nil).
    """

    name: str
    wire: str
    unit: str = ""
    meaning: str = ""

    def __post_init__(self) -> None:
        if self.wire not in SENSE_WIRE_TYPES:
            raise ValueError(f"sense key {self.name!r}: wire type {self.wire!r} is not one of "
                             f"{', '.join(SENSE_WIRE_TYPES)}")


def _no_options(table: Mapping[str, Any], where: str) -> None:
    return None


def _nothing() -> None:
    return None


@dataclass(frozen=True)
class Sensor:
    """One sensor: its name, the keys it writes, its noise, its options and its computation.

    - ``compute(model, state, rng) -> {key: array over all N agents}``: pure and vectorised,
      drawing only from ``rng``; its options are ``model.sensors.options[name]`` and its noise
      ``model.sensors.noise[name]``;
    - ``noise``: the default :class:`NoiseSpec` (``None``: the sensor has no noise table, as
      the signal, whose noise is part of its options); ``noise_keys`` the noise keys its
      ``[sensors.<name>]`` table accepts;
    - ``parse(table, where) -> options``: reads the table's other keys (``option_keys``),
      raising ``ScenarioError`` naming ``where.key``;
    - ``warm_up()``: compiles (or loads from numba's cache) the sensor's kernels;
    - ``example(tick) -> {key: value}``: a plausible reading, what ``shoal conform`` sends;
    - ``join_params(sensors) -> {name: value}``: what a carrier's join reply says of the sensor
      in ``kind_params`` (SPEC §4.2), from the run's ``SensorModel`` (e.g. the sonar's beams).
    """

    name: str
    keys: tuple[SenseKey, ...]
    compute: Compute
    noise: NoiseSpec | None = NoiseSpec()
    noise_keys: tuple[str, ...] = NOISE_KEYS
    option_keys: tuple[str, ...] = ()
    parse: Callable[[Mapping[str, Any], str], Any] = _no_options
    warm_up: Callable[[], None] = _nothing
    example: Callable[[int], dict[str, Any]] | None = None
    join_params: Callable[[Any], dict[str, Any]] | None = None
    model_fields: bool = False
    """True for the built-ins whose options are fields of ``SensorModel`` (the names ``ctl set``
    takes, e.g. ``sensors.sonar.max_range``): ``parse`` returns those fields by name. Every other
    sensor's options are ``SensorModel.options[name]``."""
    detections: bool = False
    """True for the signal: its keys are lists per detection, not one row per agent."""
    launch: Launch | None = None
    """``launch(model, state) -> finish``, ``finish(rng) -> compute's result``: a sensor whose
    kernels draw nothing can start them before the sensors ahead of it run (the sonar's casts
    begin in the helper lane of :mod:`shoal.world.lanes`); ``compute_sensors`` launches it first
    and calls ``finish`` at its place in the order, where it draws its noise as ``compute``
    would; ``finish`` is called once for every launch, also when another sensor failed first.
    ``compute`` must be ``launch(model, state)(rng)``."""
    summary: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or not self.keys:
            raise ValueError(f"a sensor needs an identifier name and at least one key, got "
                             f"{self.name!r} with {len(self.keys)} keys")
        unknown = set(self.noise_keys) - set(NOISE_KEYS)
        if unknown or (self.noise is None and self.noise_keys):
            raise ValueError(f"sensor {self.name!r}: noise keys {sorted(unknown)} unknown, or "
                             "noise keys without a default noise")

    @property
    def key_names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.keys)

    @property
    def table_keys(self) -> tuple[str, ...]:
        """Every key its ``[sensors.<name>]`` table accepts (besides ``use``)."""
        return self.noise_keys + self.option_keys

    def example_reading(self, tick: int) -> dict[str, Any]:
        """:attr:`example` of ``tick``, or a neutral value of each key's wire type."""
        if self.example is not None:
            return self.example(tick)
        return {k.name: NEUTRAL[k.wire] for k in self.keys}



def one_key(name: str, wire: str, unit: str, meaning: str, *,
            example: Callable[[int], Any] | Any, **more: Any) -> Sensor:
    """A :class:`Sensor` that writes one key, named as the sensor itself (most sensors do).

    ``example`` is that key's value in the example reading: a constant, or a function of the
    tick. ``more`` are the other fields of :class:`Sensor`.
    """
    value = example if callable(example) else (lambda tick: copy.deepcopy(example))
    return Sensor(name=name, keys=(SenseKey(name, wire, unit, meaning),),
                  example=lambda tick: {name: value(tick)}, **more)


def one_option(key: str, default: Any, *, field: str | None = None,
               read: Callable[..., Any] = read_float, **bounds: Any) -> dict[str, Any]:
    """``option_keys`` and ``parse`` of a sensor whose one option is ``key``.

    ``read(table, key, default, where=..., **bounds)`` reads it (:func:`read_float` by default,
    e.g. ``low=0.0, strict_low=True``; :func:`read_bool` for a switch); ``parse`` gives
    ``{field: value}`` (``field`` defaults to ``key``; a built-in with ``model_fields`` names
    the ``SensorModel`` field). Spread it into :class:`Sensor`:
    ``Sensor(..., **one_option("radius", 1.0, field="chemical_radius", low=0.0))``.
    """
    def parse(table: Mapping[str, Any], where: str) -> dict[str, Any]:
        return {field or key: read(table, key, default, where=where, **bounds)}

    return {"option_keys": (key,), "parse": parse}


Field = Callable[[Any, Any, np.ndarray], "np.ndarray | None"]


def at_bodies(name: str, field: Field, *, low: float | None = None) -> Compute:
    """The compute of a sensor that samples a field at each body's centre, with its noise.

    ``field(model, state, pos (N, 3))`` is the true value per body, or None where the scenario
    has no such field (the truth is then 0); the noise is clipped at ``low``.
    """
    def compute(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
        pos = state.bodies.agent_pos
        true = field(model, state, pos)
        true = np.zeros(pos.shape[0]) if true is None else np.asarray(true, dtype=np.float64)
        return {name: model.sensors.noise[name].apply(true, rng, low=low)}

    compute.__name__ = compute.__qualname__ = name
    return compute


def depth_profile(profile: str) -> Field:
    """The field of one of the water's depth profiles, ``model.water.<profile>(z)``."""
    return lambda model, state, pos: getattr(model.water, profile)(pos[:, 2])


ROW_TYPES: dict[str, tuple[str, tuple[int | None, ...]]] = {
    "float|nil": ("f", ()), "[float; 3]|nil": ("f", (3,)), "bool|nil": ("b", ()),
    "[float] (≤ 1024)": ("f", (None,)),
}
"""The wire types of one reading per agent, with the array kind and trailing shape they come
from (``None``: any length up to 1024). A scenario's own sensor uses these."""

NEUTRAL: dict[str, Any] = {
    "float|nil": 1.0, "[float; 3]|nil": [0.0, 0.0, 0.0], "bool|nil": False,
    "[float] (≤ 1024)": [1.0], "[int] (≤ 4096)": [], "[[float; 3]]": [], "[float]": [],
}
"""A valid value of each wire type (for a sensor that gives no example)."""
