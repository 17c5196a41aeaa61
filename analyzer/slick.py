"""Built-in metrics of acting on the oil (DISCOVERY §1): slick area and entropy, oil recovered.

The world's ``state`` carries each slick node as a lens-shaped patch (x, y, mean thickness h,
``slick_radius`` R; volume π R² h, protocol/SPEC.md §4.6) and the running totals
``oil_surfaced``, ``oil_recovered`` and ``oil_dispersed``.

``slick`` (on request, ``[metrics] use``) rasterises the patches on a square grid of ``cell``
metres (default 0.5) over the slick's bounding box:

- ``slick.area`` (m²): the **union** of the patches' discs, so overlapping patches count once —
  the cells whose centre lies under any patch of radius ≥ ``cell``, plus π R² for each patch
  smaller than a cell (those are added without overlap: they are at most their own total area);
- ``slick.entropy`` (bits): the Shannon entropy ``H = −Σ p_c log2 p_c`` of the oil volume over
  the cells, p_c the share of the slick's volume in cell c (each patch's lens integrated over
  the cells it covers; a patch smaller than a cell all in the cell of its centre). H is 0 for
  oil in one cell and grows by 1 bit each time the oil spreads evenly over twice the cells:
  ``2^H · cell²`` is the area the oil would cover spread evenly (its *effective area*), so a
  slick broken into many thin patches has a high entropy for its area;
- ``slick.volume`` (m³): Σ π R² h.

A grid above ``max_cells`` cells (default 4 000 000) is coarsened to that many. The raster is
redone every ``interval`` simulated seconds (default 1.0; 0: every tick) and held in between,
since a rasterised slick of thousands of patches per 10 ms tick would cost more than the tick.
All three are None when the state carries no slick radii (slick off, or an older world).

``oil_recovered`` (on request) reads the totals: ``oil_recovered`` and ``oil_dispersed`` (m³)
and their shares of ``oil_surfaced`` (``oil_recovered.share``, ``oil_dispersed.share``; None
until oil has surfaced).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from shoal.analyzer import functions as fn
from shoal.analyzer.context import Context, Setup
from shoal.analyzer.frame import Frame
from shoal.analyzer.metrics import Metric, Values
from shoal.errors import ScenarioError


def raster(slick: np.ndarray, radius: np.ndarray, cell: float,
           max_cells: int) -> tuple[float, np.ndarray, float]:
    """Rasterise lens patches ``slick (M, 3)`` with radii ``radius (M,)`` on ``cell`` m cells.

    Returns the union area (m²), the volume per cell (flat, m³) and the cell size used (larger
    than ``cell`` when the grid would pass ``max_cells``).
    """
    x, y, h = slick[:, 0], slick[:, 1], slick[:, 2]
    volume = math.pi * radius**2 * h
    lo = np.array([np.min(x - radius), np.min(y - radius)])
    span = np.array([np.max(x + radius), np.max(y + radius)]) - lo
    shape = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
    if shape.prod() > max_cells:
        cell *= math.sqrt(shape.prod() / max_cells)
        shape = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
    covered = np.zeros(tuple(shape), dtype=bool)
    mass = np.zeros(tuple(shape))
    small = radius < cell
    home = np.minimum(((np.column_stack([x, y]) - lo) / cell).astype(np.int64), shape - 1)
    np.add.at(mass, (home[small, 0], home[small, 1]), volume[small])
    area = float(np.sum(math.pi * radius[small] ** 2))
    for k in np.flatnonzero(~small):
        _deposit(covered, mass, lo, cell, x[k], y[k], radius[k], volume[k], home[k])
    return area + float(np.count_nonzero(covered)) * cell * cell, mass.ravel(), cell


def _deposit(covered: np.ndarray, mass: np.ndarray, lo: np.ndarray, cell: float, x: float,
             y: float, r: float, volume: float, home: np.ndarray) -> None:
    """Mark the cells under one patch and share its volume over them by its lens, in place."""
    ix = slice(max(int((x - r - lo[0]) / cell), 0),
               min(int((x + r - lo[0]) / cell) + 1, covered.shape[0]))
    iy = slice(max(int((y - r - lo[1]) / cell), 0),
               min(int((y + r - lo[1]) / cell) + 1, covered.shape[1]))
    cx = lo[0] + (np.arange(ix.start, ix.stop) + 0.5) * cell - x
    cy = lo[1] + (np.arange(iy.start, iy.stop) + 0.5) * cell - y
    lens = np.maximum(1.0 - (cx[:, None] ** 2 + cy[None, :] ** 2) / (r * r), 0.0)
    covered[ix, iy] |= lens > 0.0
    total = lens.sum()
    if total > 0.0:
        mass[ix, iy] += volume * lens / total
    else:  # no cell centre under it: all in the cell of its centre
        mass[home[0], home[1]] += volume


class SlickCover(Metric):
    """The slick's union area, volume entropy and volume; see the module docstring."""

    name = "slick"
    keys = ("cell", "interval", "max_cells")

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.cell = self.positive_option("cell", 0.5)
        self.interval = float(self.option("interval", 1.0))
        if self.interval < 0.0:
            raise ScenarioError(f"{where}.interval", f"expected simulated seconds >= 0, got "
                                f"{self.interval!r}")
        self.max_cells = int(self.option("max_cells", 4_000_000, int))
        if self.max_cells < 1:
            raise ScenarioError(f"{where}.max_cells", f"expected an integer >= 1, got "
                                f"{self.max_cells!r}")
        self._next = -math.inf
        self._last: Values = {"slick.area": None, "slick.entropy": None, "slick.volume": None}

    def update(self, frame: Frame, ctx: Context) -> Values:
        if frame.slick_radius is None:
            return dict(self._last)
        if frame.time + 1e-9 < self._next:
            return dict(self._last)
        self._next = frame.time + self.interval
        if frame.slick.shape[0] == 0:
            self._last = {"slick.area": 0.0, "slick.entropy": 0.0, "slick.volume": 0.0}
        else:
            area, mass, _ = raster(frame.slick, frame.slick_radius, self.cell, self.max_cells)
            self._last = {"slick.area": area, "slick.entropy": fn.shannon_entropy(mass),
                          "slick.volume": float(mass.sum())}
        return dict(self._last)


class OilRecovered(Metric):
    """Oil skimmed and dispersed since the start, and their shares of the oil that surfaced."""

    name = "oil_recovered"
    keys = ()

    def update(self, frame: Frame, ctx: Context) -> Values:
        oil = frame.oil
        if oil is None:
            return {"oil_recovered": None, "oil_recovered.share": None, "oil_dispersed": None,
                    "oil_dispersed.share": None}
        surfaced, recovered, dispersed = oil
        share = surfaced > 0.0
        return {"oil_recovered": recovered,
                "oil_recovered.share": recovered / surfaced if share else None,
                "oil_dispersed": dispersed,
                "oil_dispersed.share": dispersed / surfaced if share else None}
