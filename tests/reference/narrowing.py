"""The numpy arithmetic of the compiled seabed narrowing (the tests' reference)."""

from __future__ import annotations

import numpy as np

from shoal.world.physics.narrowing import SeabedNarrowing


def candidates_numpy(self: SeabedNarrowing, p0: np.ndarray, p1: np.ndarray,
                     radius: np.ndarray) -> np.ndarray:
    """:meth:`candidates` in plain numpy (the reference for the compiled pass)."""
    low = np.minimum(p0[:, 2], p1[:, 2]) - radius
    near = low <= self.top
    if not near.any():
        return near
    idx = np.flatnonzero(near)
    top = self.neighbourhood_max(p0[idx], p1[idx], radius[idx])
    wide = np.isnan(top)
    if wide.any():
        k = np.flatnonzero(wide)
        top[k] = self.footprint_max(p0[idx[k]], p1[idx[k]], radius[idx[k]])
    near[idx] = low[idx] <= top + 1e-9
    return near
