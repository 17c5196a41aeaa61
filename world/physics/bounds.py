"""Kinematic bounds: the per-kind speed cap, the sea surface, the world's edges and moorings.

- **Speed cap**: the ground speed is scaled down to ``speed_max`` (direction kept).
- **Sea surface**: a body's top may not leave the water, ``z <= -radius``; a body above that
  is put back on it and its upward velocity is killed (``v_z = min(v_z, 0)``: inelastic, so a
  buoyant body comes to rest at the surface instead of bouncing).
- **World edges**: the terrain's horizontal extent is walled; a centre closer than a radius to
  an edge is put back and its outward velocity component is killed.
- **Moorings**: a tethered node stays within ``tether_length`` of its anchor; when the line is
  taut the outward radial velocity is removed (the line does not stretch or bounce).
"""

from __future__ import annotations

import numpy as np

from shoal.world.physics import kernel


def cap_speed(
    vel: np.ndarray, speed_max: np.ndarray, speed_max_sq: np.ndarray | None = None
) -> None:
    """Scale rows of ``vel (N, 3)`` in place so that ``|v| <= speed_max``."""
    speed2 = np.einsum("ij,ij->i", vel, vel)
    over = speed2 > (speed_max * speed_max if speed_max_sq is None else speed_max_sq)
    if over.any():
        vel[over] *= (speed_max[over] / np.sqrt(speed2[over]))[:, None]


def sea_surface(pos: np.ndarray, vel: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Hold ``z <= -radius`` in place; return the ``(N,)`` mask of bodies at the surface."""
    above = pos[:, 2] > -radius
    if above.any():
        pos[above, 2] = -radius[above]
        vel[above, 2] = np.minimum(vel[above, 2], 0.0)
    return above


def world_edges(
    pos: np.ndarray,
    vel: np.ndarray,
    radius: np.ndarray,
    bounds: tuple[float, float, float, float],
    radius_max: float | None = None,
) -> np.ndarray | None:
    """Keep centres within ``bounds (x_min, y_min, x_max, y_max)`` shrunk by a radius, in place.

    Returns the indices of the bodies that were put back, or None if none was. One compiled
    pass (:func:`shoal.world.physics.kernel.wall_bodies`); ``radius_max`` is no longer needed.
    """
    if pos.shape[0] == 0:
        return None
    if not (pos.dtype == np.float64 and pos.flags.c_contiguous and vel.dtype == np.float64
            and vel.flags.c_contiguous):
        raise ValueError("world_edges: pos and vel must be float64 arrays in C order (they are "
                         f"changed in place), got {pos.dtype} and {vel.dtype}")
    moved = np.empty(pos.shape[0], dtype=np.bool_)
    count = kernel.wall_bodies(pos, vel, kernel.kernel_array(radius), float(bounds[0]),
                               float(bounds[1]), float(bounds[2]), float(bounds[3]), moved)
    return np.flatnonzero(moved) if count else None


def tether_velocity(
    pos: np.ndarray,
    vel: np.ndarray,
    anchor: np.ndarray,
    length: np.ndarray,
    dt: float,
    tethered: np.ndarray,
) -> None:
    """Remove, in place, the outward radial velocity of taut moorings after this step's motion."""
    idx = np.flatnonzero(tethered)
    off = pos[idx] + vel[idx] * dt - anchor[idx]
    dist = np.sqrt(np.einsum("ij,ij->i", off, off))
    taut = dist > length[idx]
    if taut.any():
        k = idx[taut]
        radial = off[taut] / dist[taut][:, None]
        out = np.maximum(np.einsum("ij,ij->i", vel[k], radial), 0.0)
        vel[k] -= out[:, None] * radial


def tether_position(
    pos: np.ndarray, anchor: np.ndarray, length: np.ndarray, tethered: np.ndarray
) -> np.ndarray | None:
    """Pull tethered nodes back onto the sphere of radius ``length`` about the anchor, in place.

    Returns the indices of the nodes pulled back, or None.
    """
    idx = np.flatnonzero(tethered)
    off = pos[idx] - anchor[idx]
    dist = np.sqrt(np.einsum("ij,ij->i", off, off))
    taut = dist > length[idx]
    if not taut.any():
        return None
    k = idx[taut]
    pos[k] = anchor[k] + off[taut] * (length[k] / dist[taut])[:, None]
    return k
