"""The sensor model: which sensors each kind carries, every sensor's noise, sonar and signal.

Read from the scenario's ``[sensors.<name>]`` tables (every table and key optional; defaults are
realistic for small AUVs and moored nodes) plus each ``[kinds.<name>] sensors = [...]`` list.
Units of every key are the reading's own (see docs/sensors.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol

import numpy as np

from shoal.errors import ScenarioError
from shoal.world.sensors.frames import beam_vectors
from shoal.world.sensors.noise import NOISE_KEYS, NoiseSpec, check_finite, read_bool, read_float

SENSOR_NAMES: tuple[str, ...] = (
    "chemical", "slick", "temperature", "pressure", "conductance", "flow", "battery",
    "accelerometer", "compass", "collision", "sonar", "signal",
)
"""Every sensor, in the fixed order in which they are computed (and draw their noise)."""

DEFAULT_NOISE: dict[str, NoiseSpec] = {
    # Optical/fluorometric oil sensor (droplets per m³; one droplet in the default 1 m sampling
    # sphere is 0.24 per m³).
    "chemical": NoiseSpec(sigma=0.05, resolution=0.001),
    # Slick thickness (m): ~1 µm repeatability of an optical film gauge.
    "slick": NoiseSpec(sigma=1e-6, resolution=1e-7),
    # CTD-grade sensors (SBE-like): °C, dbar, mS/cm.
    "temperature": NoiseSpec(sigma=0.005, resolution=0.001),
    "pressure": NoiseSpec(sigma=0.02, resolution=0.01),
    "conductance": NoiseSpec(sigma=0.005, resolution=0.001),
    # Flow (DVL/ADCP-like, m/s per axis), battery fraction, MEMS accelerometer (m/s² per axis).
    "flow": NoiseSpec(sigma=0.01, resolution=0.001),
    "battery": NoiseSpec(sigma=0.002, resolution=0.001),
    "accelerometer": NoiseSpec(sigma=0.02, resolution=0.001),
    # Magnetic compass (degrees, heading and pitch).
    "compass": NoiseSpec(sigma=1.0, resolution=0.1),
    # Impact switch: a small chance to miss an impact.
    "collision": NoiseSpec(dropout=0.001),
    # Altimeter/obstacle sonar (m): centimetre noise, an occasional lost echo.
    "sonar": NoiseSpec(sigma=0.05, resolution=0.01, dropout=0.01),
}

EXTRA_KEYS: dict[str, tuple[str, ...]] = {
    "chemical": ("radius",),
    "slick": ("depth",),
    "accelerometer": ("include_gravity",),
    "sonar": ("beams", "max_range", "bodies", "neighbours", "step"),
}
SIGNAL_KEYS: tuple[str, ...] = (
    "source_level", "spreading", "absorption", "detection", "range_scale", "width",
    "max_range", "strength_sigma", "strength_resolution", "angle_sigma", "angle_sigma_per_m",
    "los_step",
)
DETECTION_LAWS: tuple[str, ...] = ("gaussian", "logistic")
DEFAULT_BEAMS: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0, -45.0), (0.0, -90.0))
"""Default sonar beams, (azimuth, elevation) degrees: ahead, ahead-down and down (altimeter)."""


class KindLike(Protocol):
    """What the sensor model needs of a kind (``shoal.world.bodies.KindSpec``)."""

    name: str
    sensors: tuple[str, ...]


@dataclass(frozen=True)
class SonarSpec:
    """Sonar beams ``(B, 3)`` unit vectors in the body frame; ranges in metres from the hull."""

    beams_deg: tuple[tuple[float, float], ...] = DEFAULT_BEAMS
    max_range: float = 50.0
    bodies: bool = True
    neighbours: int = 6
    """Other bodies tested per agent: its nearest ``neighbours`` within reach."""
    step: float = 0.0
    """Sampling step (m) near the seabed; 0 picks half the terrain's grid spacing."""

    def __post_init__(self) -> None:
        check_finite(self, ("max_range", "step"))
        if self.max_range <= 0 or self.step < 0 or not (
                isinstance(self.neighbours, int) and 0 <= self.neighbours <= 1024):
            raise ValueError(f"sonar needs max_range > 0, step >= 0, neighbours in 0..1024; "
                             f"got {self}")

    @cached_property
    def beams(self) -> np.ndarray:
        """``(B, 3)`` unit beam vectors in the body frame (computed once, read-only)."""
        az, el = np.array(self.beams_deg, dtype=np.float64).reshape(-1, 2).T
        beams = np.ascontiguousarray(beam_vectors(az, el))
        beams.setflags(write=False)
        return beams


@dataclass(frozen=True)
class SignalSpec:
    """How an emitter's signal is perceived: strength, detection and direction noise."""

    source_level: float = 170.0
    """dB re 1 µPa at 1 m."""
    spreading: float = 20.0
    """Spreading loss in dB per decade of range: 20 spherical, 10 cylindrical."""
    absorption: float = 1.0
    """dB per km (≈ 1 dB/km near 10 kHz, Thorp)."""
    detection: str = "gaussian"
    """``gaussian``: p = exp(-(d/range_scale)^2); ``logistic``: 1/(1+exp((d-range_scale)/width))."""
    range_scale: float = 300.0
    width: float = 30.0
    max_range: float = 1000.0
    strength_sigma: float = 1.0
    strength_resolution: float = 0.1
    angle_sigma: float = 0.01
    """Direction noise (rad) at zero range; grows by ``angle_sigma_per_m`` per metre."""
    angle_sigma_per_m: float = 0.0005
    los_step: float = 0.0
    """Line-of-sight sampling step (m); 0 picks the terrain's grid spacing."""

    def __post_init__(self) -> None:
        numbers = ("source_level", "spreading", "absorption", "range_scale", "width",
                   "max_range", "strength_sigma", "strength_resolution", "angle_sigma",
                   "angle_sigma_per_m", "los_step")
        check_finite(self, numbers)
        if self.detection not in DETECTION_LAWS:
            raise ValueError(f"signal detection must be one of {DETECTION_LAWS}, "
                             f"got {self.detection!r}")
        if min(self.range_scale, self.width, self.max_range) <= 0 or min(
                getattr(self, n) for n in numbers[1:] if n != "source_level") < 0:
            raise ValueError(f"signal parameters out of range: {self}")

    def p_detect(self, distance: np.ndarray) -> np.ndarray:
        """Probability of detecting an unobstructed emitter at ``distance`` metres."""
        if self.detection == "gaussian":
            p = np.exp(-np.square(distance / self.range_scale))
        else:
            p = 1.0 / (1.0 + np.exp(np.clip((distance - self.range_scale) / self.width, -60, 60)))
        return np.where(distance <= self.max_range, p, 0.0)

    def strength(self, distance: np.ndarray) -> np.ndarray:
        """Noise-free received level (dB) at ``distance`` metres (1 m minimum)."""
        d = np.maximum(distance, 1.0)
        return self.source_level - self.spreading * np.log10(d) - self.absorption * d / 1000.0


@dataclass(frozen=True)
class SensorModel:
    """Per-kind sensor suites and every sensor's configuration (constant for a run)."""

    suites: Mapping[str, frozenset[str]] = field(default_factory=dict)
    noise: Mapping[str, NoiseSpec] = field(default_factory=lambda: dict(DEFAULT_NOISE))
    chemical_radius: float = 1.0
    slick_depth: float = 0.5
    include_gravity: bool = True
    sonar: SonarSpec = SonarSpec()
    signal: SignalSpec = SignalSpec()

    def __post_init__(self) -> None:
        check_finite(self, ("chemical_radius", "slick_depth"))
        if self.chemical_radius <= 0 or self.slick_depth < 0:
            raise ValueError(f"sensors need chemical_radius > 0 and slick_depth >= 0, got "
                             f"{self.chemical_radius}, {self.slick_depth}")
        if not isinstance(self.include_gravity, bool):
            raise ValueError(f"include_gravity must be a bool, got {self.include_gravity!r}")

    def suite(self, kind_name: str) -> frozenset[str]:
        """The sensors a kind carries (empty for a kind not declared)."""
        return self.suites.get(kind_name, frozenset())

    def carriers(self, model: Any, state: Any, name: str) -> np.ndarray:
        """``(N,)`` bool: the alive agents whose kind carries sensor ``name`` (read-only)."""
        from shoal.world.sensors.plan import plan_for

        return plan_for(self, model.bodies).carriers(name, state.bodies.agent_alive)

    def without_noise(self) -> SensorModel:
        """The same model with every noise source off (detection probability stays)."""
        from dataclasses import replace

        signal = replace(self.signal, strength_sigma=0.0, strength_resolution=0.0,
                         angle_sigma=0.0, angle_sigma_per_m=0.0)
        return replace(self, noise={n: NoiseSpec.off() for n in DEFAULT_NOISE}, signal=signal)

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
            if name not in SENSOR_NAMES:
                raise ScenarioError(f"{where}.{name}", _unknown(name, SENSOR_NAMES, "sensor"))
            if not isinstance(table[name], Mapping):
                raise ScenarioError(f"{where}.{name}", f"expected a table, got {table[name]!r}")
        noise: dict[str, NoiseSpec] = {}
        for name, default in DEFAULT_NOISE.items():
            sub = table.get(name, {})
            here = f"{where}.{name}"
            allowed = ("dropout",) if name == "collision" else NOISE_KEYS
            allowed = allowed + EXTRA_KEYS.get(name, ())
            for key in sub:
                if key not in allowed:
                    raise ScenarioError(f"{here}.{key}", _unknown(key, allowed, "key"))
            noise[name] = NoiseSpec.from_config(sub, default, where=here)
        chem = table.get("chemical", {})
        slick = table.get("slick", {})
        acc = table.get("accelerometer", {})
        return cls(
            suites=_suites(kinds, where),
            noise=noise,
            chemical_radius=read_float(chem, "radius", 1.0, where=f"{where}.chemical",
                                       low=0.0, strict_low=True),
            slick_depth=read_float(slick, "depth", 0.5, where=f"{where}.slick", low=0.0),
            include_gravity=read_bool(acc, "include_gravity", True,
                                      where=f"{where}.accelerometer"),
            sonar=_sonar(table.get("sonar", {}), f"{where}.sonar"),
            signal=_signal(table.get("signal", {}), f"{where}.signal"),
        )


def _unknown(name: str, valid: Iterable[str], what: str) -> str:
    return f"unknown {what} {name!r}; valid: {', '.join(valid)}"


def _suites(kinds: Iterable[KindLike] | Mapping[str, KindLike], where: str) -> dict:
    items = kinds.values() if isinstance(kinds, Mapping) else kinds
    prefix = where.rsplit(": ", 1)[0] + ": " if ": " in where else ""
    suites: dict[str, frozenset[str]] = {}
    for kind in items:
        names = tuple(getattr(kind, "sensors", ()) or ())
        for i, name in enumerate(names):
            if name not in SENSOR_NAMES:
                raise ScenarioError(f"{prefix}kinds.{kind.name}.sensors[{i}]",
                                    _unknown(name, SENSOR_NAMES, "sensor"))
        suites[kind.name] = frozenset(names)
    return suites


def _sonar(sub: Mapping[str, Any], where: str) -> SonarSpec:
    beams = sub.get("beams", DEFAULT_BEAMS)
    if not isinstance(beams, (list, tuple)) or not beams:
        raise ScenarioError(f"{where}.beams", "expected a non-empty list of [azimuth, elevation]"
                            f" pairs in degrees, got {beams!r}")
    parsed = []
    for i, beam in enumerate(beams):
        ok = isinstance(beam, (list, tuple)) and len(beam) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
            and abs(v) <= 360.0 for v in beam)
        if not ok:
            raise ScenarioError(f"{where}.beams[{i}]", "expected [azimuth, elevation] in "
                                f"degrees (finite, |value| <= 360), got {beam!r}")
        parsed.append((float(beam[0]), float(beam[1])))
    return SonarSpec(
        beams_deg=tuple(parsed),
        max_range=read_float(sub, "max_range", 50.0, where=where, low=0.0, strict_low=True),
        bodies=read_bool(sub, "bodies", True, where=where),
        neighbours=_count(sub, "neighbours", 6, where),
        step=read_float(sub, "step", 0.0, where=where, low=0.0),
    )


def _count(sub: Mapping[str, Any], key: str, default: int, where: str) -> int:
    value = sub.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 1024:
        raise ScenarioError(f"{where}.{key}", f"expected an integer in 0..1024, got {value!r}")
    return value


def _signal(sub: Mapping[str, Any], where: str) -> SignalSpec:
    for key in sub:
        if key not in SIGNAL_KEYS:
            raise ScenarioError(f"{where}.{key}", _unknown(key, SIGNAL_KEYS, "key"))
    detection = sub.get("detection", "gaussian")
    if detection not in DETECTION_LAWS:
        raise ScenarioError(f"{where}.detection",
                            f"expected \"gaussian\" or \"logistic\", got {detection!r}")
    d = SignalSpec()

    def num(key: str, **bounds: Any) -> float:
        return read_float(sub, key, getattr(d, key), where=where, **bounds)

    return SignalSpec(
        source_level=num("source_level"),
        spreading=num("spreading", low=0.0),
        absorption=num("absorption", low=0.0),
        detection=detection,
        range_scale=num("range_scale", low=0.0, strict_low=True),
        width=num("width", low=0.0, strict_low=True),
        max_range=num("max_range", low=0.0, strict_low=True),
        strength_sigma=num("strength_sigma", low=0.0),
        strength_resolution=num("strength_resolution", low=0.0),
        angle_sigma=num("angle_sigma", low=0.0),
        angle_sigma_per_m=num("angle_sigma_per_m", low=0.0),
        los_step=num("los_step", low=0.0),
    )
