"""Measurement noise shared by the sensors: gaussian error, bias, resolution and dropout.

A :class:`NoiseSpec` is read from a scenario's ``[sensors.<name>]`` table (keys ``sigma``,
``bias``, ``resolution``, ``dropout``) and applied to a whole array of true values at once:

    measured = round((true + bias + sigma * N(0, 1)) / resolution) * resolution

then clipped to the sensor's physical range, and a whole reading (one row) is replaced by ``NaN``
with probability ``dropout``. Draws come only from the passed generator, in a fixed order
(gaussian for every element first, then one uniform per agent), and only for the parts that are
switched on, so a seed fixes every reading.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.errors import ScenarioError

NOISE_KEYS: tuple[str, ...] = ("sigma", "bias", "resolution", "dropout")


def read_float(
    table: Mapping[str, Any], key: str, default: float, *, where: str,
    low: float | None = None, high: float | None = None, strict_low: bool = False,
) -> float:
    """``table[key]`` as a finite float within bounds, else a ScenarioError naming the key."""
    if key not in table:
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}.{key}", f"expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{where}.{key}", f"expected a finite number, got {value!r}")
    if low is not None and (value < low or (strict_low and value == low)):
        relation = ">" if strict_low else ">="
        raise ScenarioError(f"{where}.{key}", f"expected a number {relation} {low}, got {value!r}")
    if high is not None and value > high:
        raise ScenarioError(f"{where}.{key}", f"expected a number <= {high}, got {value!r}")
    return value


def read_bool(table: Mapping[str, Any], key: str, default: bool, *, where: str) -> bool:
    """``table[key]`` as a bool, else a ScenarioError naming the key."""
    if key not in table:
        return default
    value = table[key]
    if not isinstance(value, bool):
        raise ScenarioError(f"{where}.{key}", f"expected true or false, got {value!r}")
    return value


def check_finite(spec: object, names: tuple[str, ...]) -> None:
    """Raise ValueError unless every named attribute of ``spec`` is a finite number."""
    for name in names:
        value = getattr(spec, name)
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
                math.isfinite(value)):
            raise ValueError(f"{type(spec).__name__}.{name} must be a finite number, "
                             f"got {value!r}")


def quantise(values: np.ndarray, resolution: float) -> np.ndarray:
    """Round ``values`` in place to multiples of ``resolution`` (> 0) and return them.

    A power-of-ten resolution rounds to decimals, so 0.1 gives 89.3 and not 89.30000000000001.
    """
    decimals = -math.log10(resolution)
    if abs(decimals - round(decimals)) < 1e-9:
        return np.round(values, int(round(decimals)), out=values)
    np.round(values / resolution, out=values)
    values *= resolution
    return values


@dataclass(frozen=True)
class NoiseSpec:
    """Noise of one sensor. ``sigma``/``bias``/``resolution`` are in the reading's unit.

    ``resolution = 0`` means no quantisation; ``dropout`` is the probability that a whole
    reading is lost in a tick.
    """

    sigma: float = 0.0
    bias: float = 0.0
    resolution: float = 0.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        check_finite(self, ("sigma", "bias", "resolution", "dropout"))
        if self.sigma < 0 or self.resolution < 0 or not 0 <= self.dropout <= 1:
            raise ValueError(f"noise needs sigma >= 0, resolution >= 0 and dropout in [0, 1]; "
                             f"got {self}")

    @classmethod
    def off(cls) -> NoiseSpec:
        """No noise at all: readings equal the ground truth."""
        return cls()

    @classmethod
    def from_config(
        cls, table: Mapping[str, Any], default: NoiseSpec, *, where: str
    ) -> NoiseSpec:
        """Read the noise keys of one ``[sensors.<name>]`` table over ``default``."""
        return cls(
            sigma=read_float(table, "sigma", default.sigma, where=where, low=0.0),
            bias=read_float(table, "bias", default.bias, where=where),
            resolution=read_float(table, "resolution", default.resolution, where=where, low=0.0),
            dropout=read_float(table, "dropout", default.dropout, where=where, low=0.0, high=1.0),
        )

    def apply(
        self,
        true: np.ndarray,
        rng: np.random.Generator,
        *,
        low: float | None = None,
        high: float | None = None,
    ) -> np.ndarray:
        """Measured values for ``true`` of shape ``(N,)`` or ``(N, k)``; a new float64 array.

        Dropped readings (whole rows) are ``NaN``. ``low``/``high`` clip to the physical range.
        """
        out = np.array(true, dtype=np.float64)
        if self.sigma > 0.0:
            out += rng.normal(0.0, self.sigma, size=out.shape)
        if self.bias != 0.0:
            out += self.bias
        if self.resolution > 0.0:
            quantise(out, self.resolution)
        if low is not None or high is not None:
            np.clip(out, low, high, out=out)
        if self.dropout > 0.0:
            lost = rng.random(out.shape[0]) < self.dropout
            out[lost] = np.nan
        return out

    def lost(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n,)`` bool: which of ``n`` readings drop out this tick (no draw when off)."""
        if self.dropout > 0.0:
            return rng.random(n) < self.dropout
        return np.zeros(n, dtype=bool)
