"""The line-of-sight test of :mod:`shoal.router.los` as one compiled numba kernel.

Same rule and same arithmetic as the numpy version (``LineOfSight._clear_pairs``): per pair,
a stack of pieces is refined level by level against the per-level min/max vertex windows, and
only the pieces still undecided at the end are sampled on the segment's lattice ``t = k/n``
against the bilinear height. Per pair the work stops at the first blocked piece or sample, so a
blocked pair costs a handful of steps and a clear one a few dozen. ``tests/test_router_los.py``
checks that it equals the numpy version and ``shoal.world.terrain.line_of_sight``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

_STACK = 4096


@numba.njit(cache=True, nogil=True)
def _fine_piece(ax, ay, az, ddx, ddy, ddz, n, t0, t1, flat, nx, ny, x0, y0, inv_dx, inv_dy):
    first = max(math.ceil(t0 * n - 1e-9), 0.0)
    last = min(math.floor(t1 * n + 1e-9), n)
    i = first
    while i <= last:
        t = i / n
        u = (ax + t * ddx - x0) * inv_dx
        v = (ay + t * ddy - y0) * inv_dy
        u = min(max(u, 0.0), nx - 1.0)
        v = min(max(v, 0.0), ny - 1.0)
        ci = min(int(u), nx - 2)
        cj = min(int(v), ny - 2)
        fu = u - ci
        fv = v - cj
        k = cj * nx + ci
        h00 = flat[k]
        h10 = flat[k + 1]
        h01 = flat[k + nx]
        h11 = flat[k + nx + 1]
        south = h00 + fu * (h10 - h00)
        north = h01 + fu * (h11 - h01)
        h = south + fv * (north - south)
        if az + t * ddz < h:
            return True
        i += 1.0
    return False


@numba.njit(cache=True, nogil=True)
def clear_kernel(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    flat: NDArray[np.float64],
    nx: int,
    ny: int,
    x0: float,
    y0: float,
    dx: float,
    dy: float,
    step: float,
    blocks: NDArray[np.int64],
    level_max: NDArray[np.float64],
    level_min: NDArray[np.float64],
    top: float,
    surface: bool,
    out: NDArray[np.bool_],
) -> None:
    """``out[k]`` = segment ``a[k] → b[k]`` clears the seabed (see the module text)."""
    ncx = nx - 1
    ncy = ny - 1
    inv_dx = 1.0 / dx
    inv_dy = 1.0 / dy
    levels = blocks.shape[0]
    st0 = np.empty(_STACK)
    st1 = np.empty(_STACK)
    slv = np.empty(_STACK, np.int64)
    for p in range(a.shape[0]):
        ax, ay, az = a[p, 0], a[p, 1], a[p, 2]
        bx, by, bz = b[p, 0], b[p, 1], b[p, 2]
        if not (np.isfinite(ax) and np.isfinite(ay) and np.isfinite(az) and np.isfinite(bx)
                and np.isfinite(by) and np.isfinite(bz)):
            out[p] = False
            continue
        if surface and (az > 0.0 or bz > 0.0):
            out[p] = False
            continue
        if min(az, bz) > top:
            out[p] = True
            continue
        ddx, ddy, ddz = bx - ax, by - ay, bz - az
        du, dv = ddx * inv_dx, ddy * inv_dy
        au, av = (ax - x0) * inv_dx, (ay - y0) * inv_dy
        n = max(math.ceil(math.hypot(ddx, ddy) / step), 1.0)
        blocked = False
        top_of_stack = 0
        st0[0], st1[0], slv[0] = 0.0, 1.0, 0
        top_of_stack = 1
        while top_of_stack > 0 and not blocked:
            top_of_stack -= 1
            t0, t1, lv = st0[top_of_stack], st1[top_of_stack], slv[top_of_stack]
            if lv == levels:
                blocked = _fine_piece(ax, ay, az, ddx, ddy, ddz, n, t0, t1, flat, nx, ny,
                                      x0, y0, inv_dx, inv_dy)
                continue
            span = t1 - t0
            cells = max(abs(du), abs(dv)) * (span * (1.0 / blocks[lv]))
            m = max(math.ceil(cells), 1.0)
            mi = int(m)
            if top_of_stack + mi > _STACK:  # too deep to keep: settle this piece finely
                blocked = _fine_piece(ax, ay, az, ddx, ddy, ddz, n, t0, t1, flat, nx, ny,
                                      x0, y0, inv_dx, inv_dy)
                continue
            for k in range(mi - 1, -1, -1):  # pushed in reverse: handled in order
                e0 = t0 + span * (k / m)
                e1 = t1 if k == mi - 1 else t0 + span * ((k + 1) / m)
                tm = 0.5 * (e0 + e1)
                ci = min(max(int(au + du * tm), 0), ncx - 1)
                cj = min(max(int(av + dv * tm), 0), ncy - 1)
                cell = cj * ncx + ci
                z0 = az + ddz * e0
                z1 = az + ddz * e1
                if max(z0, z1) < level_min[lv, cell]:
                    blocked = True
                    break
                if min(z0, z1) <= level_max[lv, cell]:
                    st0[top_of_stack] = e0
                    st1[top_of_stack] = e1
                    slv[top_of_stack] = lv + 1
                    top_of_stack += 1
        out[p] = not blocked
