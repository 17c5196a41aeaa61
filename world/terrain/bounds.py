"""Bounds on the seabed over rectangles of the grid, in constant time per query.

The grid's cells are grouped into square blocks of ``block`` cells; each block holds the
highest and the lowest vertex of its cells (the bilinear seabed in a cell stays between its
lowest and highest corner). 2-D sparse tables over the blocks answer "highest (lowest) vertex
in blocks ``[bi0..bi1] x [bj0..bj1]``" with four look-ups, for any number of rectangles at once.
Line of sight uses them to settle the parts of segments that are clearly above, or clearly
below, the seabed without sampling them.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from shoal.world.terrain.heightfield import Terrain

#: At most this many blocks along an axis (the table holds ~ (log2 of it)^2 copies).
MAX_BLOCKS = 128
#: The smallest block side in cells.
MIN_BLOCK = 4


def _sparse_table(base: NDArray[np.float64], reduce: np.ufunc) -> NDArray[np.float64]:
    """``table[ky, kx, j, i]`` = ``reduce`` over blocks ``j..j+2^ky-1`` x ``i..i+2^kx-1``."""
    nby, nbx = base.shape
    levels_x, levels_y = nbx.bit_length(), nby.bit_length()
    table = np.zeros((levels_y, levels_x, nby, nbx))
    table[0, 0] = base
    for kx in range(1, levels_x):
        w = 1 << (kx - 1)
        prev = table[0, kx - 1]
        table[0, kx] = prev
        reduce(prev[:, : nbx - w], prev[:, w:], out=table[0, kx, :, : nbx - w])
    for ky in range(1, levels_y):
        w = 1 << (ky - 1)
        table[ky] = table[ky - 1]
        reduce(table[ky - 1, :, : nby - w], table[ky - 1, :, w:], out=table[ky, :, : nby - w])
    return table.ravel()


@dataclass(frozen=True, eq=False)
class SeabedBound:
    """Range-maximum and range-minimum tables of a terrain's blocks (see the module docstring)."""

    block: int
    nbx: int
    nby: int
    levels_x: int
    high: NDArray[np.float64]  # (levels_y, levels_x, nby, nbx) flattened
    low: NDArray[np.float64]
    log2: NDArray[np.intp]  # floor(log2(length)) for length 0..max(nbx, nby)

    @classmethod
    def build(cls, terrain: Terrain) -> SeabedBound:
        h = terrain.heights
        corners = (h[:-1, :-1], h[:-1, 1:], h[1:, :-1], h[1:, 1:])
        cell_high = np.maximum(np.maximum(corners[0], corners[1]), np.maximum(*corners[2:]))
        cell_low = np.minimum(np.minimum(corners[0], corners[1]), np.minimum(*corners[2:]))
        ncy, ncx = cell_high.shape
        block = MIN_BLOCK
        while -(-max(ncx, ncy) // block) > MAX_BLOCKS:
            block *= 2
        nby, nbx = -(-ncy // block), -(-ncx // block)

        def blocks(cells: NDArray[np.float64], reduce: np.ufunc) -> NDArray[np.float64]:
            padded = np.full((nby * block, nbx * block), np.nan)
            padded[:ncy, :ncx] = cells
            padded[ncy:, :] = padded[ncy - 1 : ncy, :]  # repeat the last cells: no new values
            padded[:, ncx:] = padded[:, ncx - 1 : ncx]
            return reduce.reduce(padded.reshape(nby, block, nbx, block), axis=(1, 3))

        log2 = np.zeros(max(nbx, nby) + 1, dtype=np.intp)
        for length in range(2, log2.size):
            log2[length] = log2[length // 2] + 1
        return cls(
            block, nbx, nby, nbx.bit_length(),
            _sparse_table(blocks(cell_high, np.maximum), np.maximum),
            _sparse_table(blocks(cell_low, np.minimum), np.minimum),
            log2,
        )  # fmt: skip

    def blocks_of(
        self, fx: NDArray[np.float64], fy: NDArray[np.float64], shape: tuple[int, int]
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Block indices of the cells holding clamped grid coordinates ``fx, fy``."""
        ny, nx = shape
        bi = (np.minimum(fx, nx - 2) * (1.0 / self.block)).astype(np.intp)
        bj = (np.minimum(fy, ny - 2) * (1.0 / self.block)).astype(np.intp)
        return bi, bj

    def extremes(
        self,
        bi0: NDArray[np.intp],
        bi1: NDArray[np.intp],
        bj0: NDArray[np.intp],
        bj1: NDArray[np.intp],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Highest and lowest vertex over blocks ``bi0..bi1`` (x) by ``bj0..bj1`` (y), inclusive."""
        kx = self.log2[bi1 - bi0 + 1]
        ky = self.log2[bj1 - bj0 + 1]
        plane = (ky * self.levels_x + kx) * (self.nby * self.nbx)
        bi_hi = bi1 - (1 << kx) + 1
        row_lo = plane + bj0 * self.nbx
        row_hi = plane + (bj1 - (1 << ky) + 1) * self.nbx
        corners = (row_lo + bi0, row_lo + bi_hi, row_hi + bi0, row_hi + bi_hi)
        high = np.maximum(
            np.maximum(self.high[corners[0]], self.high[corners[1]]),
            np.maximum(self.high[corners[2]], self.high[corners[3]]),
        )
        low = np.minimum(
            np.minimum(self.low[corners[0]], self.low[corners[1]]),
            np.minimum(self.low[corners[2]], self.low[corners[3]]),
        )
        return high, low


_BOUNDS: weakref.WeakKeyDictionary[Terrain, SeabedBound] = weakref.WeakKeyDictionary()


def seabed_bound(terrain: Terrain) -> SeabedBound:
    """The (cached) :class:`SeabedBound` of ``terrain``."""
    found = _BOUNDS.get(terrain)
    if found is None:
        found = SeabedBound.build(terrain)
        _BOUNDS[terrain] = found
    return found
