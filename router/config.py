"""The scenario's ``[channel]`` table: which channel model the router applies, and its constants.

```toml
[channel]
model = "acoustic+optical"        # "ideal" | "acoustic" | "optical" | "acoustic+optical"
los_step_m = 1.0                  # line-of-sight sampling step (m)
los_engine = "terrain"            # or "router": the router's own (faster) LOS kernel
[channel.acoustic]
frequency_khz = 25.0  source_level_db = 170.0  bandwidth_hz = 5000.0  bit_rate = 1000.0
sound_speed = 1500.0              # m/s, or "gsw" for the water column's profile
[channel.optical]
water_type = "coastal"            # or attenuation_per_m = 0.3
```

For a single-medium model the medium's keys may also sit directly in ``[channel]``. Without
``model`` the model follows the sub-tables present (none: ``ideal``). Every key, its unit and
its default is listed in docs/router.md; unknown keys and bad values raise
:class:`shoal.errors.ScenarioError` naming ``where.key``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from shoal.router.detection import MODULATIONS
from shoal.router.optical import WATER_TYPE_ATTENUATION_PER_M

from shoal.errors import ScenarioError

MODELS = ("ideal", "acoustic", "optical", "acoustic+optical")
MEDIA = ("acoustic", "optical")


@dataclass(frozen=True)
class AcousticConfig:
    """Acoustic modem and channel constants (units in the names; see docs/router.md)."""

    frequency_khz: float = 25.0
    source_level_db: float = 170.0  # dB re 1 µPa at 1 m
    bandwidth_hz: float = 5000.0
    bit_rate: float = 1000.0  # bit/s
    overhead_bits: int = 32  # preamble + header added to every frame's payload bits
    spreading_k: float = 1.5
    shipping: float = 0.5  # shipping activity s in [0, 1]
    wind_m_s: float = 5.0
    modulation: str = "bfsk"
    threshold_db: float = 0.0  # least SINR (dB, after fading) the modem can detect
    rician_k: float = math.inf  # Rician K factor; inf = no fading, 0 = Rayleigh
    shadowing_db: float = 20.0  # extra loss of a path blocked by the seabed
    sound_speed: float | str = 1500.0  # m/s, or "gsw"
    max_frame_bytes: int = 256
    deliver_corrupted: bool = False
    interference: bool = True
    half_duplex: bool = True


@dataclass(frozen=True)
class OpticalConfig:
    """Optical modem and water constants (units in the names; see docs/router.md)."""

    attenuation_per_m: float = 0.15  # beam attenuation c (m⁻¹); or set water_type
    divergence_rad: float = 0.5  # full cone angle
    aperture_m2: float = 0.01
    power_w: float = 1.0
    threshold_w: float = 1e-8
    bit_rate: float = 1.0e6
    overhead_bits: int = 32
    max_frame_bytes: int = 4096
    half_duplex: bool = True


@dataclass(frozen=True)
class ChannelConfig:
    """The router's whole channel configuration."""

    model: str = "ideal"
    acoustic: AcousticConfig | None = None
    optical: OpticalConfig | None = None
    los_step_m: float = 1.0
    max_frame_bytes: int = 65536  # the ideal channel's limit
    los_engine: str = "terrain"  # "terrain" (the world's kernel) or "router" (see los.py)

    @property
    def media(self) -> tuple[str, ...]:
        """The media this model carries (the ideal channel carries both, unchanged)."""
        return MEDIA if self.model == "ideal" else tuple(self.model.split("+"))

    def frame_limit_bytes(self, medium: str) -> int:
        """Largest payload accepted on ``medium``."""
        if self.model == "ideal":
            return self.max_frame_bytes
        cfg = self.acoustic if medium == "acoustic" else self.optical
        assert cfg is not None
        return cfg.max_frame_bytes

    @classmethod
    def from_config(cls, table: Mapping[str, Any] | None, *, where: str) -> ChannelConfig:
        """Parse a scenario's ``[channel]`` table (``None`` or ``{}`` is the ideal channel)."""
        table = dict(table or {})
        if not isinstance(table, dict):
            raise ScenarioError(where, "expected a table")
        model = table.pop("model", None)
        subs = {m: table.pop(m) for m in MEDIA if m in table}
        if model is None:
            model = "+".join(m for m in MEDIA if m in subs) or "ideal"
        # max_frame_bytes in [channel] itself is the ideal channel's; otherwise a medium's key
        shared = ("los_step_m", "los_engine") + (("max_frame_bytes",) if model == "ideal" else ())
        common = {k: table.pop(k) for k in shared if k in table}
        if model not in MODELS:
            raise ScenarioError(f"{where}.model", f"expected one of {MODELS}, got {model!r}")
        media = () if model == "ideal" else tuple(model.split("+"))
        for medium in subs:
            if medium not in media:
                raise ScenarioError(f"{where}.{medium}", f"model {model!r} does not use {medium}")
        if table:  # flat medium keys in [channel] itself
            if len(media) != 1:
                raise ScenarioError(
                    f"{where}.{sorted(table)[0]}",
                    f"unknown key for model {model!r} (medium keys go in [channel.acoustic] "
                    "or [channel.optical])",
                )
            subs[media[0]] = {**table, **dict(subs.get(media[0], {}))}
        los_step = _number(common, "los_step_m", 1.0, where, low=1e-3)
        engine = common.get("los_engine", "terrain")
        if engine not in ("terrain", "router"):
            raise ScenarioError(f"{where}.los_engine", f"expected 'terrain' or 'router', "
                                                       f"got {engine!r}")
        max_bytes = _integer(common, "max_frame_bytes", 65536, where, low=1)
        acoustic = optical = None
        if "acoustic" in media:
            acoustic = _acoustic(subs.get("acoustic", {}), f"{where}.acoustic")
        if "optical" in media:
            optical = _optical(subs.get("optical", {}), f"{where}.optical")
        return cls(model, acoustic, optical, los_step, max_bytes, engine)


def _table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ScenarioError(where, f"expected a table, got {type(value).__name__}")
    return dict(value)


def _number(
    t: Mapping[str, Any], key: str, default: float, where: str, *, low: float | None = None,
    high: float | None = None, allow_inf: bool = False,
) -> float:
    value = t.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}.{key}", f"expected a number, got {value!r}")
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise ScenarioError(f"{where}.{key}", f"expected a finite number, got {value!r}")
    if low is not None and value < low:
        raise ScenarioError(f"{where}.{key}", f"expected >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ScenarioError(f"{where}.{key}", f"expected <= {high}, got {value!r}")
    return value


def _integer(t: Mapping[str, Any], key: str, default: int, where: str, *, low: int) -> int:
    value = t.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ScenarioError(f"{where}.{key}", f"expected an integer >= {low}, got {value!r}")
    return int(value)


def _boolean(t: Mapping[str, Any], key: str, default: bool, where: str) -> bool:
    value = t.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"{where}.{key}", f"expected true or false, got {value!r}")
    return value


def _check_keys(t: Mapping[str, Any], allowed: set[str], where: str) -> None:
    for key in t:
        if key not in allowed:
            raise ScenarioError(f"{where}.{key}", f"unknown key; expected one of {sorted(allowed)}")


def _acoustic(value: Any, where: str) -> AcousticConfig:
    t = _table(value, where)
    _check_keys(t, {f.name for f in fields(AcousticConfig)}, where)
    d = AcousticConfig()
    modulation = t.get("modulation", d.modulation)
    if modulation not in MODULATIONS:
        raise ScenarioError(f"{where}.modulation", f"expected one of {MODULATIONS}")
    speed: float | str = t.get("sound_speed", d.sound_speed)
    if speed != "gsw":
        speed = _number(t, "sound_speed", 1500.0, where, low=1300.0, high=1700.0)
    rician = t.get("rician_k", d.rician_k)
    if isinstance(rician, str) and rician.lower() in ("none", "inf"):
        rician = math.inf
    rician = _number({"rician_k": rician}, "rician_k", d.rician_k, where, low=0.0, allow_inf=True)
    return AcousticConfig(
        frequency_khz=_number(t, "frequency_khz", d.frequency_khz, where, low=0.01, high=1000.0),
        source_level_db=_number(t, "source_level_db", d.source_level_db, where),
        bandwidth_hz=_number(t, "bandwidth_hz", d.bandwidth_hz, where, low=1.0),
        bit_rate=_number(t, "bit_rate", d.bit_rate, where, low=1.0),
        overhead_bits=_integer(t, "overhead_bits", d.overhead_bits, where, low=0),
        spreading_k=_number(t, "spreading_k", d.spreading_k, where, low=0.0, high=3.0),
        shipping=_number(t, "shipping", d.shipping, where, low=0.0, high=1.0),
        wind_m_s=_number(t, "wind_m_s", d.wind_m_s, where, low=0.0, high=100.0),
        modulation=modulation,
        threshold_db=_number(t, "threshold_db", d.threshold_db, where),
        rician_k=rician,
        shadowing_db=_number(t, "shadowing_db", d.shadowing_db, where, low=0.0),
        sound_speed=speed,
        max_frame_bytes=_integer(t, "max_frame_bytes", d.max_frame_bytes, where, low=1),
        deliver_corrupted=_boolean(t, "deliver_corrupted", d.deliver_corrupted, where),
        interference=_boolean(t, "interference", d.interference, where),
        half_duplex=_boolean(t, "half_duplex", d.half_duplex, where),
    )


def _optical(value: Any, where: str) -> OpticalConfig:
    t = _table(value, where)
    _check_keys(t, {f.name for f in fields(OpticalConfig)} | {"water_type"}, where)
    d = OpticalConfig()
    if "water_type" in t and "attenuation_per_m" in t:
        raise ScenarioError(f"{where}.water_type", "give water_type or attenuation_per_m, not both")
    if "water_type" in t:
        kind = t["water_type"]
        if kind not in WATER_TYPE_ATTENUATION_PER_M:
            raise ScenarioError(
                f"{where}.water_type", f"expected one of {sorted(WATER_TYPE_ATTENUATION_PER_M)}"
            )
        attenuation = WATER_TYPE_ATTENUATION_PER_M[kind]
    else:
        attenuation = _number(t, "attenuation_per_m", d.attenuation_per_m, where, low=0.0)
    return OpticalConfig(
        attenuation_per_m=attenuation,
        divergence_rad=_number(t, "divergence_rad", d.divergence_rad, where, low=1e-6, high=3.1),
        aperture_m2=_number(t, "aperture_m2", d.aperture_m2, where, low=1e-8),
        power_w=_number(t, "power_w", d.power_w, where, low=0.0),
        threshold_w=_number(t, "threshold_w", d.threshold_w, where, low=1e-30),
        bit_rate=_number(t, "bit_rate", d.bit_rate, where, low=1.0),
        overhead_bits=_integer(t, "overhead_bits", d.overhead_bits, where, low=0),
        max_frame_bytes=_integer(t, "max_frame_bytes", d.max_frame_bytes, where, low=1),
        half_duplex=_boolean(t, "half_duplex", d.half_duplex, where),
    )
