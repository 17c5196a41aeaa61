"""Advection and diffusion of a concentration on a masked 3-D grid, each exactly mass-conserving.

Both kernels work on cell *contents* (concentration × the uniform cell volume, so moving
concentration is moving mass) over a boolean ``water (nx, ny, nz)`` mask: cells below the
seabed are solid, and nothing enters them.

**Advection** is a forward (mass-pushing) semi-Lagrangian remap: each water cell's content
travels with the water for one step and is shared among the eight cells around its landing
point with trilinear (cloud-in-cell) weights. The weights sum to one, so mass is conserved to
rounding, no concentration goes negative, and any step length is stable. A share landing in a
solid cell stays where it was (the seabed blocks it), a share landing above the top layer goes
to the top layer (the sea surface is a lid), and a share landing outside the grid's sides
leaves the domain and is counted as outflow. In a uniform current the remap keeps the first
moment exact; a fractional shift f (in cells) adds f(1 − f) cell² of numerical variance per step
along that axis, none for whole-cell shifts.

**Diffusion** is backward Euler along each axis in turn (a Lie splitting): per line, the
tridiagonal system (1 + r n_i) C_i − r C_{i−1} − r C_{i+1} = C_i⁰, r = K dt / dx², with no flux
through faces to a solid cell or the grid's edge (n_i the water neighbours of cell i). Its
columns sum to one, so it conserves mass to rounding; it is unconditionally stable and keeps
the sign; away from walls it adds exactly 2 K dt of variance per step along the axis, the
continuous law's growth.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def remap(content: np.ndarray, shift: np.ndarray, water: np.ndarray) -> tuple[np.ndarray, float]:
    """Push ``content (nx, ny, nz)`` by ``shift (nx, ny, nz, 3)`` cells: (new content, outflow)."""
    nx, ny, nz = content.shape
    out = np.zeros_like(content)
    outflow = 0.0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                m = content[i, j, k]
                if m == 0.0 or not water[i, j, k]:
                    continue
                fx = i + shift[i, j, k, 0]
                fy = j + shift[i, j, k, 1]
                fz = k + shift[i, j, k, 2]
                i0, j0, k0 = math.floor(fx), math.floor(fy), math.floor(fz)
                wx, wy, wz = fx - i0, fy - j0, fz - k0
                kept = 0.0
                for a in range(2):
                    ux = wx if a else 1.0 - wx
                    for b in range(2):
                        uy = wy if b else 1.0 - wy
                        for c in range(2):
                            w = ux * uy * (wz if c else 1.0 - wz)
                            if w == 0.0:
                                continue
                            ii, jj, kk = i0 + a, j0 + b, min(k0 + c, nz - 1)
                            if kk < 0:
                                kept += w
                            elif ii < 0 or ii >= nx or jj < 0 or jj >= ny:
                                outflow += w * m
                            elif not water[ii, jj, kk]:
                                kept += w
                            else:
                                out[ii, jj, kk] += w * m
                out[i, j, k] += kept * m
    return out, outflow


@numba.njit(cache=True, nogil=True)
def diffuse_axis(content: np.ndarray, water: np.ndarray, r: float) -> None:
    """Backward-Euler diffusion along the middle axis of ``content (a, n, m)``, in place.

    A line is one tridiagonal system (the Thomas algorithm); a face to a solid cell has no
    coupling, which splits the line into independent runs, and solid cells are left as they
    are. The sweeps run over the whole ``(n, m)`` slab with the contiguous axis innermost, so
    one kernel serves the x pass (a = 1), the y pass and the z pass (m = 1) without copies.
    """
    na, n, m = content.shape
    upper = np.zeros((n, m))
    rhs = np.zeros((n, m))
    for p in range(na):
        for i in range(n):
            for q in range(m):
                if not water[p, i, q]:
                    continue
                left = r if i > 0 and water[p, i - 1, q] else 0.0
                right = r if i < n - 1 and water[p, i + 1, q] else 0.0
                denom = 1.0 + left + right
                value = content[p, i, q]
                if left > 0.0:  # the sub-diagonal is -left
                    denom += left * upper[i - 1, q]
                    value += left * rhs[i - 1, q]
                upper[i, q] = -right / denom
                rhs[i, q] = value / denom
        for i in range(n - 1, -1, -1):
            for q in range(m):
                if not water[p, i, q]:
                    continue
                if upper[i, q] == 0.0:
                    content[p, i, q] = rhs[i, q]
                else:
                    content[p, i, q] = rhs[i, q] - upper[i, q] * content[p, i + 1, q]


def diffuse(content: np.ndarray, water: np.ndarray, dt: float, diffusivity: np.ndarray,
            cell: np.ndarray) -> np.ndarray:
    """Backward-Euler diffusion along x, y then z; ``diffusivity`` and ``cell`` are ``(3,)``."""
    out = np.array(content, dtype=np.float64, order="C")
    wet = np.ascontiguousarray(water)
    nx, ny, nz = out.shape
    shapes = ((1, nx, ny * nz), (nx, ny, nz), (nx * ny, nz, 1))
    for axis, shape in enumerate(shapes):
        r = float(diffusivity[axis]) * dt / float(cell[axis]) ** 2
        if r > 0.0:
            diffuse_axis(out.reshape(shape), wet.reshape(shape), r)
    return out
