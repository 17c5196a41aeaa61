"""Acoustic travel time along straight paths: a fixed sound speed or the water column's profile.

With a profile ``c(z)`` (from ``WaterModel.sound_speed_at``, TEOS-10 via ``gsw``) the travel
time of a straight ray from depth ``z_a`` to ``z_b`` that is ``d`` metres long is

    t = d · (1 / (z_b − z_a)) ∫ dz / c(z)          (t = d / c(z_a) when z_a = z_b)

i.e. the distance times the mean slowness over the depths the ray crosses. The slowness
integral is tabulated once (trapezoid rule on a fine depth grid) and interpolated.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SoundSpeed:
    """Travel times of straight acoustic paths; build with :meth:`fixed` or :meth:`profile`."""

    fixed_m_s: float | None
    depth_m: FloatArray  # (D,) increasing, >= 0 (depth = −z)
    slowness_integral: FloatArray  # (D,) ∫₀^depth dz / c  (s)
    slowness_s_m: FloatArray  # (D,) 1 / c at each depth

    @classmethod
    def fixed(cls, speed_m_s: float) -> SoundSpeed:
        """A uniform sound speed (m/s)."""
        empty = np.zeros(0)
        return cls(float(speed_m_s), empty, empty, empty)

    @classmethod
    def profile(
        cls, sound_speed_at: Callable[[FloatArray], FloatArray], max_depth_m: float,
        step_m: float = 0.5,
    ) -> SoundSpeed:
        """Tabulate ``sound_speed_at(z)`` (z negative below sea level) down to ``max_depth_m``."""
        depth = np.arange(0.0, max_depth_m + 2 * step_m, step_m)
        slowness = 1.0 / np.asarray(sound_speed_at(-depth), dtype=np.float64)
        integral = np.concatenate(
            [[0.0], np.cumsum(0.5 * (slowness[1:] + slowness[:-1]) * np.diff(depth))]
        )
        return cls(None, depth, integral, slowness)

    def travel_time_s(self, distance_m: ArrayLike, z_a: ArrayLike, z_b: ArrayLike) -> FloatArray:
        """Travel time (s) of straight paths of ``distance_m`` between heights ``z_a``, ``z_b``."""
        d = np.asarray(distance_m, dtype=np.float64)
        if self.fixed_m_s is not None:
            return d / self.fixed_m_s
        da = np.maximum(-np.asarray(z_a, dtype=np.float64), 0.0)
        db = np.maximum(-np.asarray(z_b, dtype=np.float64), 0.0)
        ia = np.interp(da, self.depth_m, self.slowness_integral)
        ib = np.interp(db, self.depth_m, self.slowness_integral)
        dz = db - da
        flat = np.abs(dz) < 1e-6
        mean_slowness = np.where(
            flat, np.interp(da, self.depth_m, self.slowness_s_m), (ib - ia) / np.where(flat, 1, dz)
        )
        return d * mean_slowness

    def speed_m_s(self, z: ArrayLike) -> FloatArray:
        """Sound speed (m/s) at heights ``z``."""
        z = np.asarray(z, dtype=np.float64)
        if self.fixed_m_s is not None:
            return np.full(z.shape, self.fixed_m_s)
        return 1.0 / np.interp(np.maximum(-z, 0.0), self.depth_m, self.slowness_s_m)
