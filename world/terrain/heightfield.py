"""The seabed as a rectangular heightfield of equidistant vertices.

:class:`Terrain` holds heights ``(ny, nx)`` in metres (z up, sea level 0; row ``j`` is
``y = y0 + j * dy`` from south to north, column ``i`` is ``x = x0 + i * dx`` from west to east).
Between vertices the seabed is the bilinear interpolation of the four corners of the cell
(:meth:`Terrain.height_at`); for collision the same vertices form a triangle mesh with each
cell split along its south-west to north-east diagonal (:meth:`Terrain.to_mesh`,
:meth:`Terrain.normal_at`, :meth:`Terrain.mesh_height_at`). Both agree exactly at vertices.
Points outside the grid are clamped to its edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from shoal.errors import TerrainError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

#: The smallest usable grid: one cell.
MIN_VERTICES = 2


def _pair(value: Any, name: str, source: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise TerrainError(f"{source}: {name} must be two numbers, got {value!r}") from err
    if not (np.isfinite(a) and np.isfinite(b)):
        raise TerrainError(f"{source}: {name} must be finite, got ({a}, {b})")
    return a, b


def clamp(values: NDArray[np.float64], high: float) -> NDArray[np.float64]:
    """Clamp ``values`` to ``[0, high]`` in place and return them (cheaper than ``np.clip``)."""
    np.maximum(values, 0.0, out=values)
    return np.minimum(values, high, out=values)


def _cell_coefficients(heights: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per vertex ``(j, i)``: ``h00, h10 - h00, h01 - h00, h11 - h10 - h01 + h00`` of its cell.

    ``(ny * nx, 4)``; the bilinear height at ``(i + tx, j + ty)`` is
    ``c0 + tx * (c1 + ty * c3) + ty * c2``. The last column and row hold degenerate cells (no
    rise past the edge), so clamped points on the far edges evaluate exactly to their vertex.
    """
    ny, nx = heights.shape
    c = np.zeros((ny, nx, 4))
    c[..., 0] = heights
    c[:, :-1, 1] = heights[:, 1:] - heights[:, :-1]
    c[:-1, :, 2] = heights[1:, :] - heights[:-1, :]
    c[:-1, :-1, 3] = heights[1:, 1:] - heights[1:, :-1] - heights[:-1, 1:] + heights[:-1, :-1]
    return c.reshape(ny * nx, 4)


@dataclass(frozen=True, eq=False)
class Terrain:
    """A heightfield: ``heights (ny, nx)`` metres, ``origin (x0, y0)`` and ``spacing (dx, dy)``.

    ``origin`` is the south-west vertex. ``source`` names where the heights came from (a file,
    or a description) and appears in error messages. The heights array is stored as a
    read-only C-contiguous float64 copy. Equality is identity (arrays do not compare as bools).
    """

    heights: NDArray[np.float64]
    origin: tuple[float, float] = (0.0, 0.0)
    spacing: tuple[float, float] = (1.0, 1.0)
    source: str = "<array>"
    #: Per-vertex bilinear coefficients of its cell, ``(ny * nx, 4)`` (derived, read-only).
    cells: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        source = str(self.source)
        try:
            heights = np.array(self.heights, dtype=np.float64, order="C", copy=True)
        except (TypeError, ValueError) as err:
            raise TerrainError(f"{source}: heights are not numbers ({err})") from err
        if heights.ndim != 2:
            raise TerrainError(
                f"{source}: heights must be a 2-D array (ny, nx), got shape {heights.shape}"
            )
        ny, nx = heights.shape
        if ny < MIN_VERTICES or nx < MIN_VERTICES:
            raise TerrainError(
                f"{source}: grid of {nx} x {ny} vertices is too small; "
                f"need at least {MIN_VERTICES} x {MIN_VERTICES}"
            )
        bad = ~np.isfinite(heights)
        if bad.any():
            j, i = (int(v) for v in np.argwhere(bad)[0])
            raise TerrainError(
                f"{source}: {int(bad.sum())} height(s) are NaN or infinite "
                f"(first at row {j}, column {i}: {heights[j, i]})"
            )
        origin = _pair(self.origin, "origin", source)
        spacing = _pair(self.spacing, "spacing", source)
        if spacing[0] <= 0 or spacing[1] <= 0:
            raise TerrainError(f"{source}: spacing must be positive, got {spacing}")
        heights.setflags(write=False)
        object.__setattr__(self, "heights", heights)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "spacing", spacing)
        object.__setattr__(self, "source", source)
        cells = _cell_coefficients(heights)
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)

    def __repr__(self) -> str:
        ny, nx = self.shape
        return (
            f"Terrain({nx} x {ny} vertices, origin={self.origin}, spacing={self.spacing}, "
            f"heights {self.min_height:.2f}..{self.max_height:.2f} m, source={self.source!r})"
        )

    # ------------------------------------------------------------------ sizes
    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``: vertices along y (rows) and along x (columns)."""
        ny, nx = self.heights.shape
        return int(ny), int(nx)

    @property
    def size_x(self) -> float:
        """Extent west to east in metres, ``(nx - 1) * dx``."""
        return (self.shape[1] - 1) * self.spacing[0]

    @property
    def size_y(self) -> float:
        """Extent south to north in metres, ``(ny - 1) * dy``."""
        return (self.shape[0] - 1) * self.spacing[1]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the grid in metres."""
        x0, y0 = self.origin
        return x0, y0, x0 + self.size_x, y0 + self.size_y

    @cached_property
    def min_height(self) -> float:
        """The lowest vertex, metres."""
        return float(self.heights.min())

    @cached_property
    def max_height(self) -> float:
        """The highest vertex, metres (no point of the seabed is higher)."""
        return float(self.heights.max())

    # ------------------------------------------------------------ queries
    def cell_coords(self, xy: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Fractional grid coordinates ``(fx, fy)`` of ``xy (..., 2)``, clamped to the grid."""
        xy = np.asarray(xy, dtype=np.float64)
        ny, nx = self.shape
        fx = (xy[..., 0] - self.origin[0]) * (1.0 / self.spacing[0])
        fy = (xy[..., 1] - self.origin[1]) * (1.0 / self.spacing[1])
        return clamp(fx, nx - 1.0), clamp(fy, ny - 1.0)

    def bilinear_cells(
        self, fx: NDArray[np.float64], fy: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Bilinear height at clamped fractional grid coordinates (see :meth:`cell_coords`)."""
        i = fx.astype(np.intp)
        j = fy.astype(np.intp)
        tx = fx - i
        ty = fy - j
        j *= self.heights.shape[1]
        j += i
        c = np.take(self.cells, j, axis=0)
        return c[..., 0] + tx * (c[..., 1] + ty * c[..., 3]) + ty * c[..., 2]

    def height_at(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Bilinear seabed height under points ``xy (K, 2)`` -> ``(K,)`` metres.

        Exact at vertices, linear along cell edges; points outside the grid take the height
        at the nearest edge point. Any leading shape ``(..., 2)`` works.
        """
        fx, fy = self.cell_coords(xy)
        return self.bilinear_cells(fx, fy)

    @cached_property
    def _kernel_args(self) -> tuple[Any, ...]:
        """The grid as :mod:`.mesh_kernel`'s kernels take it (worked out once)."""
        ny, nx = self.shape
        (x0, y0), (dx, dy) = self.origin, self.spacing
        return self.cells, nx, ny, x0, y0, dx, dy, 1.0 / dx, 1.0 / dy

    def mesh_height_at(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Height of the :meth:`to_mesh` triangle under points ``xy (K, 2)`` -> ``(K,)`` metres.

        One compiled pass (:mod:`.mesh_kernel`, like :meth:`normal_at`); the tests compare it
        with the numpy version of the same arithmetic (``tests/reference/heightfield.py``).
        """
        from shoal.world.terrain.mesh_kernel import triangle_heights

        xy = np.asarray(xy, dtype=np.float64)
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        height = np.empty(flat.shape[0])
        triangle_heights(*self._kernel_args, flat, height)
        return height.reshape(xy.shape[:-1])

    def normal_at(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Unit upward normals ``(K, 3)`` of the mesh triangle under each point ``xy (K, 2)``.

        On a cell's diagonal the south-east triangle is used.
        """
        from shoal.world.terrain.mesh_kernel import triangle_normals

        xy = np.asarray(xy, dtype=np.float64)
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        normal = np.empty((flat.shape[0], 3))
        triangle_normals(*self._kernel_args, flat, normal)
        return normal.reshape(xy.shape[:-1] + (3,))

    # ------------------------------------------------------------ export
    def vertex_positions(self) -> NDArray[np.float64]:
        """All vertices ``(ny * nx, 3)``; vertex ``j * nx + i`` is at column ``i``, row ``j``."""
        ny, nx = self.shape
        x = self.origin[0] + self.spacing[0] * np.arange(nx)
        y = self.origin[1] + self.spacing[1] * np.arange(ny)
        gx, gy = np.meshgrid(x, y)
        return np.column_stack([gx.ravel(), gy.ravel(), self.heights.ravel()])

    def to_mesh(self) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """The seabed as triangles: ``vertices (ny*nx, 3)``, ``triangles (2(nx-1)(ny-1), 3)`` int32.

        Vertex ``j * nx + i`` is the grid vertex (column ``i``, row ``j``) at its exact height,
        so the mesh agrees with :meth:`height_at` at every vertex. Each cell is split along
        its south-west to north-east diagonal into ``(v00, v10, v11)`` and ``(v00, v11, v01)``,
        both counter-clockwise seen from above (upward normals). Triangles of cell ``(i, j)``
        are ``2 * (j * (nx - 1) + i)`` and the one after it.
        """
        ny, nx = self.shape
        j, i = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
        v00 = (j * nx + i).ravel()
        v10 = v00 + 1
        v01 = v00 + nx
        v11 = v01 + 1
        triangles = np.empty((v00.size * 2, 3), dtype=np.int32)
        triangles[0::2] = np.column_stack([v00, v10, v11])
        triangles[1::2] = np.column_stack([v00, v11, v01])
        return self.vertex_positions(), triangles

    # ------------------------------------------------------------ building
