"""The numpy arithmetic of the compiled world edges (the tests' reference)."""

from __future__ import annotations

import numpy as np


def world_edges_numpy(
    pos: np.ndarray, vel: np.ndarray, radius: np.ndarray, bounds: tuple[float, float, float, float]
) -> np.ndarray | None:
    """:func:`shoal.world.physics.bounds.world_edges` in numpy."""
    xy = pos[:, :2]
    lo = np.array(bounds[:2]) + radius[:, None]
    hi = np.array(bounds[2:]) - radius[:, None]
    under = xy < lo
    over = xy > hi
    if not (under.any() or over.any()):
        return None
    np.copyto(xy, lo, where=under)
    np.copyto(xy, hi, where=over)
    vxy = vel[:, :2]
    np.copyto(vxy, np.maximum(vxy, 0.0), where=under)
    np.copyto(vxy, np.minimum(vxy, 0.0), where=over)
    return np.flatnonzero((under | over).any(axis=1))
