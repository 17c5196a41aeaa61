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

import numba
import numpy as np

from shoal.errors import ScenarioError
from shoal.world import tables

NOISE_KEYS: tuple[str, ...] = ("sigma", "bias", "resolution", "dropout")
#: ``decimals`` of a resolution that is not a power of ten.
NO_DECIMALS = -1000
_NO_NOISE = np.zeros((0, 0))
_NO_LOSS = np.zeros(0, dtype=np.bool_)


def read_float(
    table: Mapping[str, Any], key: str, default: float, *, where: str,
    low: float | None = None, high: float | None = None, strict_low: bool = False,
) -> float:
    """``table[key]`` as a finite float within bounds, else a ScenarioError naming the key.

    :func:`shoal.world.tables.number` in the sensors' spelling of the bounds.
    """
    return tables.number(table, key, default, where=where, minimum=low, maximum=high,
                         strict=strict_low)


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


def _decimals(resolution: float) -> int | None:
    """The ``d`` of a power-of-ten resolution ``10^-d``, else None."""
    decimals = -math.log10(resolution)
    if abs(decimals - round(decimals)) < 1e-9:
        return int(round(decimals))
    return None


@numba.njit(cache=True, nogil=True)
def _finish(out, noise, lost, bias, resolution, decimals, low, high):
    """In place on ``out (R, C)``: + noise, + bias, quantise, clip, NaN rows where ``lost``.

    The rounding is numpy's ``round(x, decimals)`` (scale, ``rint``, unscale) or, when
    ``decimals`` is ``NO_DECIMALS``, ``rint(x / resolution) * resolution``.
    """
    rows, cols = out.shape
    noisy = noise.shape[0] > 0
    if decimals >= 0:
        scale = 10.0 ** decimals
    elif decimals != NO_DECIMALS:
        scale = 10.0 ** (-decimals)
    else:
        scale = 1.0
    for i in range(rows):
        for k in range(cols):
            v = out[i, k]
            if noisy:
                v += noise[i, k]
            if bias != 0.0:
                v += bias
            if resolution > 0.0:
                if decimals == NO_DECIMALS:
                    v = np.rint(v / resolution) * resolution
                elif decimals >= 0:
                    v = np.rint(v * scale) / scale
                else:
                    v = np.rint(v / scale) * scale
            if v < low:
                v = low
            elif v > high:
                v = high
            out[i, k] = v
        if lost.shape[0] and lost[i]:
            for k in range(cols):
                out[i, k] = np.nan


def quantise(values: np.ndarray, resolution: float) -> np.ndarray:
    """Round ``values`` in place to multiples of ``resolution`` (> 0) and return them.

    A power-of-ten resolution rounds to decimals, so 0.1 gives 89.3 and not 89.30000000000001.
    """
    decimals = _decimals(resolution)
    if decimals is not None:
        return np.round(values, decimals, out=values)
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
        flat = out.reshape(out.shape[0], math.prod(out.shape[1:]))
        noise = (rng.normal(0.0, self.sigma, size=flat.shape) if self.sigma > 0.0
                 else _NO_NOISE)
        lost = rng.random(out.shape[0]) < self.dropout if self.dropout > 0.0 else _NO_LOSS
        _finish(flat, noise, lost, float(self.bias), float(self.resolution), self._decimals,
                -math.inf if low is None else float(low),
                math.inf if high is None else float(high))
        return out

    @property
    def _decimals(self) -> int:
        found = self.__dict__.get("_decimals_cache")
        if found is None:
            d = _decimals(self.resolution) if self.resolution > 0.0 else None
            found = NO_DECIMALS if d is None else d
            object.__setattr__(self, "_decimals_cache", found)
        return found

    def lost(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n,)`` bool: which of ``n`` readings drop out this tick (no draw when off)."""
        if self.dropout > 0.0:
            return rng.random(n) < self.dropout
        return np.zeros(n, dtype=bool)


def warm_up() -> None:
    """Compile the noise finish, with and without gaussian noise and dropout."""
    for noisy, lost in ((_NO_NOISE, _NO_LOSS), (np.zeros((2, 2)), np.ones(2, bool))):
        _finish(np.zeros((2, 2)), noisy, lost, 0.0, 0.1, 1, 0.0, 1.0)
