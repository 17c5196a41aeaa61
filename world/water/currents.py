"""The water's current field: none, a constant vector, or a grid, plus a vortex and a tide.

``CurrentField.velocity_at(pos (K, 3), t) -> (K, 3)`` m/s is the sum of three parts:

- the **base** field: zero (``kind = "none"``), one constant vector (``"constant"``), or a
  regular grid of velocity vectors (``"grid"``) interpolated trilinearly — bilinearly within a
  layer, linearly between layers — and clamped to the edge outside the grid. A grid is either
  given in the scenario or generated as a smooth divergence-free random field;
- an optional **vortex** about a vertical axis through ``centre``: Rankine (solid-body rotation
  inside ``core_radius``, irrotational outside) or Lamb–Oseen (a smooth core), both purely
  azimuthal and so divergence-free;
- an optional **tide**: ``amplitude * cos(2 pi t / period + phase)``, the same everywhere.

Coordinates: x east, y north, z up (negative below sea level); grid layers are z levels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.errors import ScenarioError
from shoal.world import tables as cfg

CURRENT_KEYS = (
    "kind", "velocity", "origin", "spacing", "levels", "velocities", "generate", "shape",
    "speed", "mean", "smoothness", "vortex", "tide",
)
VORTEX_KEYS = ("centre", "circulation", "core_radius", "profile")
TIDE_KEYS = ("amplitude", "period", "phase")


@dataclass(frozen=True)
class Vortex:
    """A vertical-axis vortex: ``circulation`` Γ m²/s (positive = counter-clockwise from above).

    Tangential speed at distance r from ``centre``:
    Rankine ``Γ r / (2π rc²)`` for r < rc and ``Γ / (2π r)`` outside;
    Lamb–Oseen ``Γ / (2π r) · (1 − exp(−r² / rc²))``.
    """

    centre: np.ndarray
    circulation: float
    core_radius: float
    profile: str = "rankine"

    def tangential_speed(self, r: np.ndarray) -> np.ndarray:
        """Azimuthal speed (m/s) at distances ``r (K,)`` from the axis."""
        gamma, rc = self.circulation, self.core_radius
        r = np.asarray(r, dtype=np.float64)
        safe = np.maximum(r, 1e-12)
        if self.profile == "rankine":
            inside = gamma * r / (2.0 * math.pi * rc * rc)
            outside = gamma / (2.0 * math.pi * safe)
            return np.where(r < rc, inside, outside)
        speed = gamma / (2.0 * math.pi * safe) * -np.expm1(-(r * r) / (rc * rc))
        return np.where(r > 0.0, speed, 0.0)

    def velocity_at(self, pos: np.ndarray) -> np.ndarray:
        """Vortex velocity ``(K, 3)`` at ``pos (K, 3)``; no vertical component."""
        dx = pos[:, 0] - self.centre[0]
        dy = pos[:, 1] - self.centre[1]
        r = np.hypot(dx, dy)
        factor = np.where(r > 0.0, self.tangential_speed(r) / np.maximum(r, 1e-12), 0.0)
        out = np.zeros((pos.shape[0], 3))
        out[:, 0] = -factor * dy
        out[:, 1] = factor * dx
        return out


@dataclass(frozen=True)
class Tide:
    """A spatially uniform oscillating current ``amplitude · cos(2π t / period + phase)``."""

    amplitude: np.ndarray
    period: float
    phase: float = 0.0

    def velocity(self, t: float) -> np.ndarray:
        return self.amplitude * math.cos(2.0 * math.pi * t / self.period + self.phase)


@dataclass(frozen=True)
class CurrentGrid:
    """Velocities on a regular grid: ``velocities (nz, ny, nx, 3)`` at z ``levels (nz,)``.

    Node (k, j, i) sits at ``(origin[0] + i dx, origin[1] + j dy, levels[k])``; levels ascend.
    """

    origin: np.ndarray
    spacing: np.ndarray
    levels: np.ndarray
    velocities: np.ndarray

    def velocity_at(self, pos: np.ndarray) -> np.ndarray:
        """Trilinear interpolation at ``pos (K, 3)``, clamped to the grid's edge."""
        nz, ny, nx, _ = self.velocities.shape
        i0, i1, tx = _axis_weights((pos[:, 0] - self.origin[0]) / self.spacing[0], nx)
        j0, j1, ty = _axis_weights((pos[:, 1] - self.origin[1]) / self.spacing[1], ny)
        if nz == 1:
            k0 = k1 = np.zeros(pos.shape[0], dtype=np.intp)
            tz = np.zeros(pos.shape[0])
        else:
            z = np.clip(pos[:, 2], self.levels[0], self.levels[-1])
            k0 = np.clip(np.searchsorted(self.levels, z, side="right") - 1, 0, nz - 2)
            k1 = k0 + 1
            tz = (z - self.levels[k0]) / (self.levels[k1] - self.levels[k0])
        flat = self.velocities.reshape(-1, 3)
        base = (k0 * ny + j0) * nx + i0
        steps = ((k1 - k0) * (ny * nx), (j1 - j0) * nx, i1 - i0)
        weights = ((1.0 - tz, tz), (1.0 - ty, ty), (1.0 - tx, tx))
        out = np.zeros((pos.shape[0], 3))
        for ck in (0, 1):
            for cj in (0, 1):
                wkj = weights[0][ck] * weights[1][cj]
                row = base + ck * steps[0] + cj * steps[1]
                for ci in (0, 1):
                    w = wkj * weights[2][ci]
                    out += w[:, None] * np.take(flat, row + ci * steps[2], axis=0)
        return out


def _axis_weights(f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower index, upper index and fraction along one grid axis of ``n`` nodes (clamped)."""
    if n == 1:
        zero = np.zeros(f.shape[0], dtype=np.intp)
        return zero, zero, np.zeros(f.shape[0])
    f = np.clip(f, 0.0, n - 1.0)
    i0 = np.minimum(np.floor(f).astype(np.intp), n - 2)
    return i0, i0 + 1, f - i0


@dataclass(frozen=True)
class CurrentField:
    """The current: base field (``kind``: none, constant or grid) + optional vortex and tide."""

    kind: str = "none"
    velocity: np.ndarray | None = None
    grid: CurrentGrid | None = None
    vortex: Vortex | None = None
    tide: Tide | None = None

    @classmethod
    def none(cls) -> CurrentField:
        return cls()

    @classmethod
    def constant(cls, velocity: Any) -> CurrentField:
        return cls(kind="constant", velocity=np.asarray(velocity, dtype=np.float64).reshape(3))

    @property
    def is_still(self) -> bool:
        """True when the water never moves (lets callers skip the field entirely)."""
        return self.kind == "none" and self.vortex is None and self.tide is None

    def velocity_at(self, pos: np.ndarray, t: float) -> np.ndarray:
        """Water velocity ``(K, 3)`` m/s at ``pos (K, 3)`` and time ``t`` s."""
        pos = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
        if self.kind == "grid":
            out = self.grid.velocity_at(pos)
        elif self.kind == "constant":
            out = np.broadcast_to(self.velocity, pos.shape).copy()
        else:
            out = np.zeros(pos.shape)
        if self.vortex is not None:
            out += self.vortex.velocity_at(pos)
        if self.tide is not None:
            out += self.tide.velocity(t)
        return out

    @classmethod
    def from_config(
        cls, table: Mapping[str, Any] | None, *, where: str, rng: np.random.Generator | None = None
    ) -> CurrentField:
        """Parse ``[water.current]``; ``rng`` is needed only for ``generate = "random"``."""
        if table is None:
            return cls.none()
        cfg.check_keys(table, CURRENT_KEYS, where=where)
        kind = cfg.choice(table, "kind", "constant", ("none", "constant", "grid"), where=where)
        velocity = grid = None
        if kind == "constant":
            velocity = cfg.vector(table, "velocity", (0.0, 0.0, 0.0), 3, where=where)
        elif kind == "grid":
            grid = _grid_from_config(table, where=where, rng=rng)
        vortex_table = cfg.subtable(table, "vortex", where=where)
        tide_table = cfg.subtable(table, "tide", where=where)
        return cls(
            kind=kind,
            velocity=velocity,
            grid=grid,
            vortex=None if vortex_table is None else _vortex(vortex_table, f"{where}.vortex"),
            tide=None if tide_table is None else _tide(tide_table, f"{where}.tide"),
        )


def _vortex(table: Mapping[str, Any], where: str) -> Vortex:
    cfg.check_keys(table, VORTEX_KEYS, where=where)
    return Vortex(
        centre=cfg.vector(table, "centre", (0.0, 0.0), 2, where=where),
        circulation=cfg.number(table, "circulation", 0.0, where=where),
        core_radius=cfg.number(table, "core_radius", 10.0, where=where, positive=True),
        profile=cfg.choice(table, "profile", "rankine", ("rankine", "lamb-oseen"), where=where),
    )


def _tide(table: Mapping[str, Any], where: str) -> Tide:
    cfg.check_keys(table, TIDE_KEYS, where=where)
    return Tide(
        amplitude=cfg.vector(table, "amplitude", (0.0, 0.0, 0.0), 3, where=where),
        period=cfg.number(table, "period", 44714.0, where=where, positive=True),
        phase=cfg.number(table, "phase", 0.0, where=where),
    )


def _grid_from_config(
    table: Mapping[str, Any], *, where: str, rng: np.random.Generator | None
) -> CurrentGrid:
    origin = cfg.vector(table, "origin", (0.0, 0.0), 2, where=where)
    spacing = cfg.vector(table, "spacing", (10.0, 10.0), 2, where=where)
    if np.any(spacing <= 0.0):
        raise ScenarioError(f"{where}.spacing", "expected two numbers > 0")
    levels = cfg.array(table.get("levels", [0.0]), (None,), where=f"{where}.levels")
    if levels.size == 0 or np.any(np.diff(levels) <= 0.0):
        raise ScenarioError(f"{where}.levels", "expected one or more strictly ascending z values")
    generate = cfg.choice(table, "generate", "none", ("none", "random"), where=where)
    if generate == "random":
        if "velocities" in table:
            raise ScenarioError(f"{where}.velocities", "give velocities or generate, not both")
        if rng is None:
            raise ScenarioError(f"{where}.generate", "a random grid needs the scenario's rng")
        shape = cfg.array(table.get("shape", [9, 9]), (2,), where=f"{where}.shape")
        if np.any(shape < 1) or np.any(shape != np.round(shape)):
            raise ScenarioError(f"{where}.shape", "expected two integers >= 1 ([ny, nx])")
        velocities = random_divergence_free(
            (levels.size, int(shape[0]), int(shape[1])),
            speed=cfg.number(table, "speed", 0.1, where=where, minimum=0.0),
            smoothness=cfg.number(table, "smoothness", 2.0, where=where, minimum=0.0),
            mean=cfg.vector(table, "mean", (0.0, 0.0, 0.0), 3, where=where),
            rng=rng,
        )
    else:
        if "velocities" not in table:
            raise ScenarioError(
                f"{where}.velocities", "a grid current needs velocities or generate"
            )
        depth = 4 if levels.size > 1 or np.ndim(table["velocities"]) == 4 else 3
        raw = cfg.array(
            table["velocities"], (None,) * (depth - 1) + (3,), where=f"{where}.velocities"
        )
        velocities = raw if raw.ndim == 4 else raw[None]
        if velocities.shape[0] != levels.size:
            raise ScenarioError(
                f"{where}.velocities",
                f"expected {levels.size} layers (one per level), got {velocities.shape[0]}",
            )
    return CurrentGrid(origin=origin, spacing=spacing, levels=levels, velocities=velocities)


def random_divergence_free(
    shape: tuple[int, int, int],
    *,
    speed: float,
    smoothness: float,
    mean: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """A smooth horizontal field ``(nz, ny, nx, 3)`` with RMS speed ``speed`` plus ``mean``.

    Drawn as a Gaussian-smoothed random stream function ψ per layer, with u = ∂ψ/∂y and
    v = −∂ψ/∂x (in grid units), so each layer is divergence-free up to discretisation.
    """
    from scipy.ndimage import gaussian_filter

    nz, ny, nx = shape
    psi = rng.standard_normal(shape)
    psi = gaussian_filter(psi, sigma=(0.0, smoothness, smoothness), mode="nearest")
    out = np.zeros((nz, ny, nx, 3))
    if ny > 1:
        out[..., 0] = np.gradient(psi, axis=1)
    if nx > 1:
        out[..., 1] = -np.gradient(psi, axis=2)
    rms = math.sqrt(float(np.mean(np.sum(out[..., :2] ** 2, axis=-1))))
    if rms > 0.0:
        out *= speed / rms
    return out + mean
