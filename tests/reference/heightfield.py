"""The numpy arithmetic of the compiled mesh queries (:mod:`shoal.world.terrain.mesh_kernel`).

Used only by the tests: the compiled ``Terrain.mesh_height_at`` and ``Terrain.normal_at`` must
give the bits these give.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.world.terrain import Terrain


def triangle_slopes(
    self: Terrain, xy: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Slopes dz/dx, dz/dy of the mesh triangle under each point, and its height, in numpy.

    The reference arithmetic of the compiled :meth:`mesh_height_at` and :meth:`normal_at`.
    """
    fx, fy = self.cell_coords(xy)
    ny, nx = self.shape
    i = np.minimum(fx.astype(np.intp), nx - 2)
    j = np.minimum(fy.astype(np.intp), ny - 2)
    tx = fx - i
    ty = fy - j
    c = np.take(self.cells, j * nx + i, axis=0)
    h00, d10, d01, twist = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    lower = tx >= ty  # south-east triangle (v00, v10, v11); else north-west (v00, v11, v01)
    sx = np.where(lower, d10, d10 + twist)  # h10 - h00 or h11 - h01
    sy = np.where(lower, d01 + twist, d01)  # h11 - h10 or h01 - h00
    height = h00 + tx * sx + ty * sy
    return sx / self.spacing[0], sy / self.spacing[1], height


def normal_at(self: Terrain, xy: ArrayLike) -> NDArray[np.float64]:
    """:meth:`normal_at` in plain numpy (the reference for the compiled pass)."""
    gx, gy, _ = triangle_slopes(self, xy)
    normal = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    normal /= np.sqrt(gx * gx + gy * gy + 1.0)[..., None]
    return normal
