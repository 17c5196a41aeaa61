"""The scenario's ``[dissolved]`` table: the grid over the terrain, its sources and parameters.

:class:`DissolvedModel` is frozen: the grid's origin, cell size and shape, the water mask (a
cell is water when its centre is above the seabed under it), the diffusivities and the point
sources. Sources come from ``[[dissolved.sources]]`` (a position and a mass rate) and, with
``leak_fraction``, from every ``[[contaminants.sources]]`` leak: a share f of the leak's oil
mass dissolves where it leaks, so its dissolved rate is f / (1 − f) times the mass rate of
the droplets it releases.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from shoal.errors import ScenarioError
from shoal.world import tables as cfg

DISSOLVED_KEYS = (
    "enabled", "species", "cell_size", "region", "depth", "diffusivity",
    "vertical_diffusivity", "motion_dt", "leak_fraction", "max_cells", "spin_up", "sources",
)
SOURCE_KEYS = ("position", "rate", "start", "stop")
SPECIES = ("oil", "salt")


@dataclass(frozen=True)
class DissolvedSource:
    """A point source of ``rate`` kg/s at ``position`` (m) during [start, stop)."""

    position: np.ndarray
    rate: float
    start: float = 0.0
    stop: float = math.inf

    @classmethod
    def from_config(cls, table: Mapping[str, Any], *, where: str) -> DissolvedSource:
        position, start, stop = cfg.point_source(table, SOURCE_KEYS, where=where)
        return cls(position, cfg.number(table, "rate", 1e-3, where=where, minimum=0.0), start,
                   stop)


@dataclass(frozen=True)
class DissolvedModel:
    """The frozen grid and parameters; ``origin`` is the centre of cell (0, 0, 0).

    ``cell (3,)`` m, ``water (nx, ny, nz)`` bool, ``diffusivity (3,)`` m²/s (x, y, z).
    """

    species: str
    origin: np.ndarray
    cell: np.ndarray
    water: np.ndarray
    diffusivity: np.ndarray
    motion_dt: float
    sources: tuple[DissolvedSource, ...]
    spin_up: float = 0.0  # s the sources starting at 0 leaked before the run's tick 0

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.water.shape

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.cell))

    @cached_property
    def centres(self) -> np.ndarray:
        """Cell centres ``(nx, ny, nz, 3)`` m (read-only)."""
        axes = [self.origin[a] + self.cell[a] * np.arange(self.shape[a]) for a in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        centres.flags.writeable = False
        return centres

    @classmethod
    def from_config(cls, table: Mapping[str, Any] | None, *, terrain: Any, where: str,
                    leaks: Sequence[Any] = ()) -> DissolvedModel | None:
        """Parse ``[dissolved]`` over ``terrain``; absent or ``enabled = false``: None."""
        if table is None:
            return None
        cfg.check_keys(table, DISSOLVED_KEYS, where=where)
        if not cfg.flag(table, "enabled", True, where=where):
            return None
        origin, cell, water = _grid(table, terrain, where)
        k = cfg.number(table, "diffusivity", 0.01, where=where, minimum=0.0)
        kz = cfg.number(table, "vertical_diffusivity", k, where=where, minimum=0.0)
        fraction = cfg.number(table, "leak_fraction", 0.0, where=where, minimum=0.0,
                              maximum=0.99)
        raw = table.get("sources", [])
        if not isinstance(raw, Sequence) or isinstance(raw, (str, bytes)):
            raise ScenarioError(f"{where}.sources", "expected a list of [[sources]] tables")
        sources = tuple(DissolvedSource.from_config(s, where=f"{where}.sources[{i}]")
                        for i, s in enumerate(raw))
        sources += tuple(_leak_source(leak, fraction) for leak in leaks if fraction > 0.0)
        model = cls(
            species=cfg.choice(table, "species", "oil", SPECIES, where=where),
            origin=origin, cell=cell, water=water, diffusivity=np.array([k, k, kz]),
            motion_dt=cfg.number(table, "motion_dt", 1.0, where=where, minimum=0.0),
            sources=sources,
            spin_up=cfg.number(table, "spin_up", 0.0, where=where, minimum=0.0, maximum=86400.0),
        )
        for i, source in enumerate(model.sources):
            if not water_near(model, source.position):
                raise ScenarioError(f"{where}.sources[{i}].position",
                                    f"{source.position.tolist()} is in the seabed or off the grid")
        return model


def _grid(table: Mapping[str, Any], terrain: Any,
          where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Origin (centre of cell 0), cell size and water mask of the grid over ``terrain``."""
    cell = cfg.vector(table, "cell_size", (2.0, 2.0, 1.0), 3, where=where)
    if np.any(cell <= 0.0):
        raise ScenarioError(f"{where}.cell_size", f"expected sizes > 0, got {cell.tolist()}")
    region = cfg.vector(table, "region", terrain.bounds, 4, where=where)
    if region[2] <= region[0] or region[3] <= region[1]:
        raise ScenarioError(f"{where}.region", "expected [x0, y0, x1, y1] with x1 > x0, y1 > y0")
    depth = cfg.number(table, "depth", max(-terrain.min_height, cell[2]), where=where,
                       positive=True)
    size = np.array([region[2] - region[0], region[3] - region[1], depth])
    shape = np.maximum(np.ceil(size / cell - 1e-9), 1).astype(int)
    limit = cfg.integer(table, "max_cells", 2_000_000, where=where, minimum=1)
    if int(np.prod(shape)) > limit:
        raise ScenarioError(f"{where}.cell_size",
                            f"a grid of {shape.tolist()} = {int(np.prod(shape))} cells is over "
                            f"max_cells = {limit}: use larger cells or a smaller region")
    origin = np.array([region[0], region[1], -depth]) + 0.5 * cell
    axes = [origin[a] + cell[a] * np.arange(shape[a]) for a in range(3)]
    gx, gy = np.meshgrid(axes[0], axes[1], indexing="ij")
    floor = terrain.height_at(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    water = axes[2][None, None, :] > floor[:, :, None]
    return origin, cell, water


def _leak_source(leak: Any, fraction: float) -> DissolvedSource:
    """The dissolving share of one droplet leak: f / (1 − f) of its droplets' oil mass rate."""
    mean_volume = math.pi / 6.0 * leak.diameter ** 3 * math.exp(4.5 * leak.diameter_spread ** 2)
    droplet_rate = leak.rate * leak.oil_density * mean_volume
    return DissolvedSource(np.asarray(leak.position, dtype=np.float64),
                           fraction / (1.0 - fraction) * droplet_rate, leak.start, leak.stop)


def water_near(model: DissolvedModel, position: np.ndarray) -> bool:
    """Whether any of the eight cells around ``position`` is a water cell of the grid."""
    index, weight = corner_weights(model, np.asarray(position, dtype=np.float64)[None, :])
    return bool(np.any(weight[0] > 0.0))


def corner_weights(model: DissolvedModel, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trilinear corners of ``pos (K, 3)`` over water cells: flat indices and weights ``(K, 8)``.

    Weights on solid or off-grid corners are dropped and the rest renormalised, so a point by
    the seabed reads (or receives) only water; all-zero weights mean no water around it.
    """
    shape = np.array(model.shape)
    f = (pos - model.origin) / model.cell
    i0 = np.floor(f).astype(np.int64)
    frac = f - i0
    index = np.zeros((pos.shape[0], 8), dtype=np.int64)
    weight = np.zeros((pos.shape[0], 8))
    for n in range(8):
        bits = np.array([(n >> 2) & 1, (n >> 1) & 1, n & 1])
        idx = i0 + bits
        w = np.prod(np.where(bits, frac, 1.0 - frac), axis=1)
        inside = np.all((idx >= 0) & (idx < shape), axis=1)
        idx = np.clip(idx, 0, shape - 1)
        flat = np.ravel_multi_index(idx.T, model.shape)
        ok = inside & model.water.ravel()[flat]
        index[:, n], weight[:, n] = flat, np.where(ok, w, 0.0)
    total = weight.sum(axis=1, keepdims=True)
    return index, np.divide(weight, total, out=np.zeros_like(weight), where=total > 0.0)
