"""Rotations between the world frame and each body's frame, vectorised over agents.

World: x east, y north, z up. Body: x forward, y left, z up (the thrusters' axes). A body is
rotated from the world by its heading ``h`` (yaw, CCW from east, about world z) and then its
pitch ``p`` (nose up positive), with no roll: ``world = Rz(h) @ Ry(-p) @ body``, so the body's
x axis is ``(cos h cos p, sin h cos p, sin p)`` in the world.
"""

from __future__ import annotations

import numba
import numpy as np

from shoal.world.physics.kernel import kernel_array


def _trig(heading: np.ndarray, pitch: np.ndarray, ndim: int) -> tuple[np.ndarray, ...]:
    shape = heading.shape + (1,) * (ndim - 2)
    ch = np.cos(heading).reshape(shape)
    sh = np.sin(heading).reshape(shape)
    cp = np.cos(pitch).reshape(shape)
    sp = np.sin(pitch).reshape(shape)
    return ch, sh, cp, sp


_TRIG: list = [None, None, None]  # copies of the latest heading and pitch, their (N, 4) trig


def body_trig(heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """``(N, 4)`` ``cos h, sin h, cos p, sin p`` of each body, for the kernels.

    The sensors of one tick rotate many vectors by the same angles: the latest angles are
    remembered (compared by value, so an array changed in place is noticed), so the
    trigonometry is done once per tick. Do not modify the result.
    """
    seen_heading, seen_pitch, trig = _TRIG
    heading, pitch = kernel_array(heading), kernel_array(pitch)
    if (seen_heading is not None and seen_heading.shape == heading.shape
            and seen_pitch.shape == pitch.shape
            and _same(seen_heading, heading, seen_pitch, pitch)):
        return trig
    trig = np.empty((heading.shape[0], 4))
    np.cos(heading, out=trig[:, 0])
    np.sin(heading, out=trig[:, 1])
    np.cos(pitch, out=trig[:, 2])
    np.sin(pitch, out=trig[:, 3])
    _TRIG[:] = np.array(heading, dtype=np.float64), np.array(pitch, dtype=np.float64), trig
    return trig


@numba.njit(cache=True, nogil=True)
def _same(a, b, c, d):
    """Whether ``a == b`` and ``c == d`` element by element (equal shapes)."""
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    for i in range(c.shape[0]):
        if c[i] != d[i]:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _into_body(vectors, trig, out):
    """:func:`world_to_body` of ``(N, 3)`` vectors, one agent at a time."""
    for i in range(vectors.shape[0]):
        ch, sh, cp, sp = trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3]
        wx, wy, wz = vectors[i, 0], vectors[i, 1], vectors[i, 2]
        xr = ch * wx + sh * wy
        out[i, 0] = cp * xr + sp * wz
        out[i, 1] = ch * wy - sh * wx
        out[i, 2] = cp * wz - sp * xr


def world_to_body(vectors: np.ndarray, heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """World-frame ``vectors`` ``(N, 3)`` or ``(N, K, 3)`` into each agent's body frame."""
    if vectors.ndim == 2:
        out = np.empty(vectors.shape, dtype=np.float64)
        _into_body(kernel_array(vectors), body_trig(heading, pitch), out)
        return out
    ch, sh, cp, sp = _trig(heading, pitch, vectors.ndim)
    wx, wy, wz = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    xr = ch * wx + sh * wy
    out = np.empty(vectors.shape, dtype=np.float64)
    out[..., 0] = cp * xr + sp * wz
    out[..., 1] = ch * wy - sh * wx
    out[..., 2] = cp * wz - sp * xr
    return out


def body_to_world(vectors: np.ndarray, heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Body-frame ``vectors`` ``(N, 3)`` or ``(N, K, 3)`` of each agent into the world frame."""
    ch, sh, cp, sp = _trig(heading, pitch, vectors.ndim)
    bx, by, bz = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    xr = cp * bx - sp * bz
    out = np.empty(vectors.shape, dtype=np.float64)
    out[..., 0] = ch * xr - sh * by
    out[..., 1] = sh * xr + ch * by
    out[..., 2] = sp * bx + cp * bz
    return out


def beam_vectors(azimuth_deg: np.ndarray, elevation_deg: np.ndarray) -> np.ndarray:
    """``(B, 3)`` unit body-frame beams: azimuth CCW from forward (towards left), elevation up."""
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    el = np.radians(np.asarray(elevation_deg, dtype=np.float64))
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def compass_bearing_deg(heading: np.ndarray) -> np.ndarray:
    """Bearing in degrees clockwise from north, in ``[0, 360)``, of a CCW-from-east yaw (rad)."""
    return np.mod(90.0 - np.degrees(heading), 360.0)


def warm_up() -> None:
    """Compile the rotation kernels (the trigonometry, its comparison, the rotation)."""
    angles = np.zeros(2)
    body_trig(angles, angles)
    body_trig(angles, angles)  # the second call compiles the comparison
    world_to_body(np.zeros((2, 3)), angles, angles)
