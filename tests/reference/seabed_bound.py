"""An upper bound on the seabed over rectangles of the grid, in constant time per query.

The grid's cells are grouped into square blocks of ``block`` cells; each block holds the
highest vertex of its cells (the bilinear seabed in a cell never rises above its highest
corner). A 2-D sparse table over the blocks answers "highest vertex in blocks
``[bi0..bi1] x [bj0..bj1]``" with four look-ups, for any number of rectangles at once. Line of
sight uses it to skip the parts of segments that are clearly above the seabed.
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
MIN_BLOCK = 8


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
    """Range-maximum table of a terrain's block maxima (see the module docstring)."""

    block: int
    nbx: int
    nby: int
    levels_x: int
    table: NDArray[np.float64]  # (levels_y, levels_x, nby, nbx) flattened
    log2: NDArray[np.intp]  # floor(log2(length)) for length 0..max(nbx, nby)

    @property
    def log2_int64(self) -> NDArray[np.int64]:
        """:attr:`log2` as int64, as the compiled kernels take it."""
        return self.log2.astype(np.int64)

    @classmethod
    def build(cls, terrain: Terrain) -> SeabedBound:
        h = terrain.heights
        cell_high = np.maximum(
            np.maximum(h[:-1, :-1], h[:-1, 1:]), np.maximum(h[1:, :-1], h[1:, 1:])
        )
        ncy, ncx = cell_high.shape
        block = MIN_BLOCK
        while -(-max(ncx, ncy) // block) > MAX_BLOCKS:
            block *= 2
        nby, nbx = -(-ncy // block), -(-ncx // block)
        padded = np.full((nby * block, nbx * block), -np.inf)
        padded[:ncy, :ncx] = cell_high
        base = padded.reshape(nby, block, nbx, block).max(axis=(1, 3))
        log2 = np.zeros(max(nbx, nby) + 1, dtype=np.intp)
        for length in range(2, log2.size):
            log2[length] = log2[length // 2] + 1
        return cls(block, nbx, nby, nbx.bit_length(), _sparse_table(base, np.maximum), log2)

    def highest(
        self,
        bi0: NDArray[np.intp],
        bi1: NDArray[np.intp],
        bj0: NDArray[np.intp],
        bj1: NDArray[np.intp],
    ) -> NDArray[np.float64]:
        """Highest vertex over blocks ``bi0..bi1`` (x) by ``bj0..bj1`` (y), inclusive."""
        kx = self.log2[bi1 - bi0 + 1]
        ky = self.log2[bj1 - bj0 + 1]
        plane = (ky * self.levels_x + kx) * (self.nby * self.nbx)
        bi_hi = bi1 - (1 << kx) + 1
        row_lo = plane + bj0 * self.nbx
        row_hi = plane + (bj1 - (1 << ky) + 1) * self.nbx
        t = self.table
        return np.maximum(
            np.maximum(t[row_lo + bi0], t[row_lo + bi_hi]),
            np.maximum(t[row_hi + bi0], t[row_hi + bi_hi]),
        )


_BOUNDS: weakref.WeakKeyDictionary[Terrain, SeabedBound] = weakref.WeakKeyDictionary()


def seabed_bound(terrain: Terrain) -> SeabedBound:
    """The (cached) :class:`SeabedBound` of ``terrain``."""
    found = _BOUNDS.get(terrain)
    if found is None:
        found = SeabedBound.build(terrain)
        _BOUNDS[terrain] = found
    return found
