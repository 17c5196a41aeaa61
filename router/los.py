"""Line of sight between many pairs of points over a bilinear heightfield, fast.

The router decides, for every sender–receiver pair, whether the straight segment between them
clears the seabed (optical links need it; blocked acoustic paths get a shadowing loss). At 1000
agents that is half a million segments per tick, so the test is hierarchical and vectorised
over all pairs at once (the levels are built here, the kernels are the geometry library's):

1. **Sea surface**: with ``surface=True`` a segment with an endpoint above the sea surface
   (z > 0) is blocked (both endpoints below it means the whole segment is). A segment with a
   non-finite endpoint is blocked; one entirely above the highest vertex is clear.
2. **Coarse levels** (pieces of at most ``P`` cells along x and along y, ``P`` = 16, 4, 1):
   each undecided piece is cut into equal sub-pieces of at most ``P`` cells. Every point of a
   sub-piece lies within ``⌈P/2⌉`` cells of the cell under its midpoint, and a bilinear cell lies
   between its lowest and highest vertex, so with the min and max vertex height over that
   window of cells (precomputed per level with min/max filters): a sub-piece whose lower end is
   above the window's max is certainly clear (dropped); one whose upper end is below the
   window's min is certainly under the seabed (its pair is blocked). The rest go one level
   finer. Pieces are bucketed by their sub-piece count so every bucket is a dense 2-D array.
3. **Fine level**: only inside the pieces still undecided, the segment is sampled on its own
   lattice ``t = k/n`` (``k = 0..n``, ``n = max(1, ⌈horizontal length / step⌉)``) against the
   bilinear height; a sample strictly below the seabed blocks the pair.

This is exactly the rule of :func:`shoal.world.terrain.line_of_sight` (the same lattice, the
same bilinear heights, the same surface bound, endpoints included), so the router and the
world's signal sensor agree; the coarse levels only skip samples whose answer they already
know. ``tests/test_router_los.py`` checks the equality on random segments. The lattice is
symmetric in the endpoints, so ``clear(a, b) == clear(b, a)`` and a broadcast needs each
unordered pair once (:meth:`LineOfSight.clear_among`).

Who answers: ``engine = "terrain"`` (the default, ``[channel] los_engine``) calls the world's
own compiled :func:`shoal.world.terrain.line_of_sight`; ``"router"`` runs the levels above in
:func:`shoal.world.terrain.geometry.clear_hierarchical`, about twice as fast on a 1000-agent
broadcast because of the "certainly under the seabed" shortcut. Both kernels are in the one
geometry library and sample with the same bilinear arithmetic; the vectorised numpy
reference of the levels is ``tests/reference/router_los.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter, minimum_filter

from shoal.router import parallel

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

ENGINES = ("terrain", "router")


@dataclass(frozen=True)
class _Level:
    block: int  # longest piece, in cells along x and along y
    block_x: float  # the same in metres
    block_y: float
    dilated_max: FloatArray  # (ncy * ncx,) highest vertex in the window around each cell
    dilated_min: FloatArray  # (ncy * ncx,) lowest vertex there


def _level(heights: FloatArray, piece: int, dx: float, dy: float) -> _Level:
    """Bounds for pieces spanning at most ``piece`` cells along x and y.

    A piece whose midpoint lies in cell (i, j) touches only cells within ``ceil(piece / 2)``
    of it, so the seabed under the piece lies between the min and max vertex of that window.
    """
    h = heights
    cell_max = np.maximum(np.maximum(h[:-1, :-1], h[:-1, 1:]), np.maximum(h[1:, :-1], h[1:, 1:]))
    cell_min = np.minimum(np.minimum(h[:-1, :-1], h[:-1, 1:]), np.minimum(h[1:, :-1], h[1:, 1:]))
    window = 2 * (-(-piece // 2)) + 1
    return _Level(
        piece,
        piece * dx,
        piece * dy,
        np.ascontiguousarray(maximum_filter(cell_max, size=window, mode="nearest")).ravel(),
        np.ascontiguousarray(minimum_filter(cell_min, size=window, mode="nearest")).ravel(),
    )


@dataclass(frozen=True)
class LineOfSight:
    """Vectorised line-of-sight tests over one heightfield (build once per run)."""

    heights: FloatArray  # (ny, nx), row j ↔ y, column i ↔ x
    origin: tuple[float, float]
    spacing: tuple[float, float]
    step: float
    levels: tuple[_Level, ...] = field(repr=False)
    engine: str = "terrain"  # "terrain": the world's shared kernel; "router": this module's

    @classmethod
    def build(
        cls,
        heights: FloatArray,
        origin: tuple[float, float],
        spacing: tuple[float, float],
        step: float = 1.0,
        blocks: tuple[int, ...] = (16, 4, 1),
        engine: str = "terrain",
    ) -> LineOfSight:
        """Precompute the coarse levels; ``step`` is the fine sampling step in metres.

        ``engine`` picks who answers :meth:`clear`: ``"terrain"`` (default) calls
        :func:`shoal.world.terrain.line_of_sight`, the kernel the world's sensors use;
        ``"router"`` runs this module's compiled kernel (same answers, about twice as fast on
        a 1000-agent broadcast, see bench/router.py).
        """
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        h = np.ascontiguousarray(heights, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ValueError(f"heights must be a 2-D grid of at least 2 × 2, got {h.shape}")
        dx, dy = float(spacing[0]), float(spacing[1])
        levels = tuple(_level(h, block, dx, dy) for block in sorted(blocks, reverse=True))
        fine = float(step)
        if not fine > 0:
            raise ValueError(f"step must be positive, got {step}")
        if fine > 0.5 * min(blocks) * min(dx, dy):
            # a finest piece might then hold no lattice sample: the "under" shortcut would be
            # unsound, so keep only the "clear" shortcut
            levels = tuple(replace(lv, dilated_min=np.full_like(lv.dilated_min, -np.inf))
                           for lv in levels)
        return cls(h, (float(origin[0]), float(origin[1])), (dx, dy), fine, levels, engine)

    @classmethod
    def from_terrain(
        cls, terrain: object, step: float = 1.0, engine: str = "terrain"
    ) -> LineOfSight:
        """Build from anything with ``heights``, ``origin`` and ``spacing`` (a ``Terrain``)."""
        t: Any = terrain
        return cls.build(t.heights, t.origin, t.spacing, step, engine=engine)

    @property
    def terrain(self) -> Any:
        """The heightfield as a :class:`shoal.world.terrain.Terrain` (built once)."""
        cache = self.__dict__.setdefault("_cache", {})
        if "terrain" not in cache:
            from shoal.world.terrain import Terrain

            cache["terrain"] = Terrain(heights=self.heights, origin=self.origin,
                                       spacing=self.spacing)
        return cache["terrain"]

    # -- public -------------------------------------------------------------------------------

    def clear(self, a: FloatArray, b: FloatArray, surface: bool = True) -> BoolArray:
        """``(K,)`` True where the segment ``a[k] → b[k]`` (``(K, 3)`` each) clears the seabed.

        With ``engine = "terrain"`` this is :func:`shoal.world.terrain.line_of_sight`; with
        ``"router"`` the levels' kernel :func:`shoal.world.terrain.geometry.clear_hierarchical`;
        both give the same answers.
        """
        a, b = np.ascontiguousarray(a, np.float64), np.ascontiguousarray(b, np.float64)
        if a.ndim != 2 or a.shape[1] != 3 or a.shape != b.shape:
            raise ValueError(f"a and b must both have shape (K, 3), got {a.shape} and {b.shape}")
        out = np.empty(a.shape[0], dtype=bool)
        if self.engine == "terrain":
            from shoal.world.terrain import line_of_sight

            def run(lo: int, hi: int) -> None:
                out[lo:hi] = line_of_sight(self.terrain, a[lo:hi], b[lo:hi], step=self.step,
                                           surface=surface)
        else:
            def run(lo: int, hi: int) -> None:
                out[lo:hi] = self.clear_router(a[lo:hi], b[lo:hi], surface)
        parallel.chunked(run, a.shape[0])  # segments are independent: threads change nothing
        return out

    def clear_router(self, a: FloatArray, b: FloatArray, surface: bool = True) -> BoolArray:
        """The levels' kernel, :func:`shoal.world.terrain.geometry.clear_hierarchical`."""
        from shoal.world.terrain import geometry

        a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
        out = np.empty(a.shape[0], dtype=bool)
        t = geometry.tables(self.terrain)
        geometry.clear_hierarchical(a, b, t.cells, t.geometry, self.step, self._blocks,
                                    self._maxes, self._mins, surface, out)
        return out

    @property
    def _blocks(self) -> NDArray[np.int64]:
        return np.array([lv.block for lv in self.levels], dtype=np.int64)

    @property
    def _maxes(self) -> FloatArray:
        return self._stacked("dilated_max")

    @property
    def _mins(self) -> FloatArray:
        return self._stacked("dilated_min")

    def _stacked(self, name: str) -> FloatArray:
        cache = self.__dict__.setdefault("_cache", {})
        if name not in cache:
            cache[name] = np.ascontiguousarray(np.stack([getattr(lv, name) for lv in self.levels]))
        return cache[name]

    def clear_among(self, pos: FloatArray, surface: bool = True) -> BoolArray:
        """``(N, N)`` symmetric matrix: True where agents i and j see each other (diagonal True)."""
        pos = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
        n = pos.shape[0]
        iu, ju = np.triu_indices(n, k=1)
        vis = np.ones((n, n), dtype=bool)
        upper = self.clear(pos[iu], pos[ju], surface)
        vis[iu, ju] = upper
        vis[ju, iu] = upper
        return vis
