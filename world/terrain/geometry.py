"""The one geometry library over the bilinear heightfield: height, line of sight, first hits.

Used by the world's terrain API (:func:`shoal.world.terrain.line_of_sight`), the sensors (sonar,
signal) and the router (:class:`shoal.router.los.LineOfSight`). The kernels that call each other
live in this file: numba's cache notices a change only in the file of the function it compiled.
Their numpy definitions, the tests' references, are in ``tests/reference/``.

A segment ``a -> b`` is sampled at ``t = k / n``, ``k = 0..n``, ``n = max(1, ceil(horizontal
length / step))``; a sample is below the seabed when its z is strictly below the bilinear height
under it (:func:`clearance`: ``c0 + tx (c1 + ty c3) + ty c2`` over :attr:`Terrain.cells`, as
:meth:`Terrain.bilinear_cells`, so both agree to the last bit; coordinates clamped to the grid).
Line of sight is blocked by any sample below (or, with ``surface``, by an endpoint above z = 0,
or a non-finite endpoint); a first hit is the crossing between the last sample above and the
first below: halvings to 1/16 of a cell, then false position (Illinois) to within 1e-10 m.
Both ways of skipping samples are sound (the answer is that of evaluating every sample):
:func:`first_below` skips runs whose lowest z clears the highest vertex of the blocks under them
(``COARSE`` and ``FINE`` cells a side); :func:`clear_hierarchical` (``los_engine = "router"``)
refines pieces against the router's dilated min/max windows and also stops at a piece certainly
under the seabed.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from shoal.world.terrain.heightfield import Terrain

#: Block sides (cells) of the two levels of height bounds.
COARSE = 32
FINE = 4
#: A crossing is refined until its clearance is within TOLERANCE metres, or its bracket within
#: 2^-CROSSING_BITS of a sample step, or CROSSING_ITERATIONS evaluations.
TOLERANCE = 1e-10
CROSSING_BITS = 24
CROSSING_ITERATIONS = 40
#: A run is skipped only when it clears the block's highest vertex by this much (metres),
#: which covers rounding in the bilinear evaluation.
MARGIN = 1e-9
#: Pieces :func:`clear_hierarchical` keeps at once per segment (deeper ones are sampled).
_STACK = 4096


@dataclass(frozen=True, eq=False)
class Tables:
    """A terrain in the kernels' layout: coefficients ``(ny*nx, 4)`` and block maxima."""

    cells: NDArray[np.float64]
    coarse: NDArray[np.float64]  # (nby, nbx) highest vertex of each COARSE block
    fine: NDArray[np.float64]  # (nby, nbx) highest vertex of each FINE block
    geometry: NDArray[np.float64]  # x0, y0, dx, dy, nx, ny, max_height


def _block_maxima(h: NDArray[np.float64], block: int) -> NDArray[np.float64]:
    """Highest vertex of cells ``[b*block, (b+1)*block)`` per block (vertices up to +block)."""
    cell_high = np.maximum(np.maximum(h[:-1, :-1], h[:-1, 1:]), np.maximum(h[1:, :-1], h[1:, 1:]))
    ncy, ncx = cell_high.shape
    nby, nbx = -(-ncy // block), -(-ncx // block)
    padded = np.full((nby * block, nbx * block), -np.inf)
    padded[:ncy, :ncx] = cell_high
    return np.ascontiguousarray(padded.reshape(nby, block, nbx, block).max(axis=(1, 3)))


_TABLES: weakref.WeakKeyDictionary[Terrain, Tables] = weakref.WeakKeyDictionary()


def tables(terrain: Terrain) -> Tables:
    """The (cached) kernel tables of ``terrain``."""
    found = _TABLES.get(terrain)
    if found is None:
        h = np.ascontiguousarray(terrain.heights, dtype=np.float64)
        ny, nx = h.shape
        (x0, y0), (dx, dy) = terrain.origin, terrain.spacing
        geometry = np.array([x0, y0, dx, dy, nx, ny, terrain.max_height], dtype=np.float64)
        cells = np.array(terrain.cells, dtype=np.float64, order="C")  # writeable: one signature
        found = Tables(cells, _block_maxima(h, COARSE), _block_maxima(h, FINE), geometry)
        _TABLES[terrain] = found
    return found


@numba.njit(cache=True, nogil=True, inline="always")
def clearance(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, t):
    """Height of the segment's point at fraction ``t`` above the bilinear seabed (grid units)."""
    fx = fx0 + t * dfx
    fy = fy0 + t * dfy
    fx = min(max(fx, 0.0), nx - 1.0)
    fy = min(max(fy, 0.0), ny - 1.0)
    i = int(fx)
    j = int(fy)
    tx = fx - i
    ty = fy - j
    k = j * nx + i
    h = cells[k, 0] + tx * (cells[k, 1] + ty * cells[k, 3]) + ty * cells[k, 2]
    return za + t * dz - h


@numba.njit(cache=True, nogil=True, inline="always")
def _run_clears(bmax, block, nx, ny, fx0, fy0, dfx, dfy, za, dz, t0, t1):
    """Whether every point of the segment between ``t0`` and ``t1`` is above ``bmax``'s blocks."""
    xa = min(max(fx0 + t0 * dfx, 0.0), nx - 1.0)
    xb = min(max(fx0 + t1 * dfx, 0.0), nx - 1.0)
    ya = min(max(fy0 + t0 * dfy, 0.0), ny - 1.0)
    yb = min(max(fy0 + t1 * dfy, 0.0), ny - 1.0)
    bi0 = min(int(min(xa, xb)), nx - 2) // block
    bi1 = min(int(max(xa, xb)), nx - 2) // block
    bj0 = min(int(min(ya, yb)), ny - 2) // block
    bj1 = min(int(max(ya, yb)), ny - 2) // block
    low = min(za + t0 * dz, za + t1 * dz) - MARGIN
    for bj in range(bj0, bj1 + 1):
        for bi in range(bi0, bi1 + 1):
            if bmax[bj, bi] >= low:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def first_below(cells, coarse, fine, nx, ny, fx0, fy0, dfx, dfy, za, dz, n):
    """Index ``k`` of the first sample ``t = k / n`` below the seabed, ``-1`` where none."""
    span = max(abs(dfx), abs(dfy)) / n  # cells per sample
    if span > 0.0:
        c_coarse = int(min(n + 1.0, COARSE / span + 1.0))
        c_fine = int(min(n + 1.0, FINE / span + 1.0))
    else:
        c_coarse = n + 1
        c_fine = n + 1
    k = 0
    while k <= n:
        k1 = min(n, k + c_coarse - 1)
        if not _run_clears(coarse, COARSE, nx, ny, fx0, fy0, dfx, dfy, za, dz, k / n, k1 / n):
            m = k
            while m <= k1:
                m1 = min(k1, m + c_fine - 1)
                if not _run_clears(fine, FINE, nx, ny, fx0, fy0, dfx, dfy, za, dz, m / n,
                                   m1 / n):
                    for s in range(m, m1 + 1):
                        if clearance(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, s / n) < 0.0:
                            return s
                m = m1 + 1
        k = k1 + 1
    return -1


@numba.njit(cache=True, nogil=True)
def crossing(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, n, j):
    """Fraction where the segment crosses the seabed between samples ``j - 1`` and ``j``.

    The bracket (clearance >= 0 at ``lo``, < 0 at ``hi``) is first halved, as the terrain's
    bisection does, until it spans at most 1/16 of a cell (so it picks the same crossing when
    a coarse step holds several, and rarely holds a kink of the bilinear surface); then
    Illinois false position (the seabed along a line is piecewise quadratic, so it converges
    in a few steps) until the clearance is within ``TOLERANCE`` m or the bracket within
    2^-CROSSING_BITS of a step.
    """
    lo, hi = (j - 1) / n, j / n
    c_lo = clearance(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, lo)
    c_hi = clearance(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, hi)
    cells_per_step = max(abs(dfx), abs(dfy)) / n
    while cells_per_step > 1.0 / 16.0:
        mid = 0.5 * (lo + hi)
        c = clearance(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, mid)
        if c < 0.0:
            hi, c_hi = mid, c
        else:
            lo, c_lo = mid, c
        cells_per_step *= 0.5
    narrow = 1.0 / n / (1 << CROSSING_BITS)
    side = 0
    for _ in range(CROSSING_ITERATIONS):
        t = (lo * c_hi - hi * c_lo) / (c_hi - c_lo)
        if not lo < t < hi:
            t = 0.5 * (lo + hi)
        c = clearance(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, t)
        if c < 0.0:
            hi, c_hi = t, c
            if side == 1:
                c_lo *= 0.5  # Illinois: the end kept twice counts half
            side = 1
        else:
            lo, c_lo = t, c
            if side == -1:
                c_hi *= 0.5
            side = -1
        if abs(c) <= TOLERANCE or hi - lo <= narrow:
            break
    t = (lo * c_hi - hi * c_lo) / (c_hi - c_lo)
    return min(max(t, lo), hi)


@numba.njit(cache=True, nogil=True, inline="always")
def _finite(ax, ay, az, bx, by, bz):
    return (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
            and math.isfinite(bx) and math.isfinite(by) and math.isfinite(bz))


@numba.njit(cache=True, nogil=True, inline="always")
def _in_grid(geometry, ax, ay, bx, by, step):
    """Grid size, the segment's start and run in grid units, and its sample count ``n``."""
    x0, y0, dx, dy = geometry[0], geometry[1], geometry[2], geometry[3]
    run_x, run_y = bx - ax, by - ay
    n = max(1, int(math.ceil(math.hypot(run_x, run_y) / step)))
    return (int(geometry[4]), int(geometry[5]), (ax - x0) / dx, (ay - y0) / dy, run_x / dx,
            run_y / dy, n)


@numba.njit(cache=True, nogil=True)
def segment_hit(cells, coarse, fine, geometry, ax, ay, az, bx, by, bz, step):
    """First fraction in [0, 1] where ``a -> b`` meets the seabed; ``inf`` none, ``nan`` bad."""
    if not _finite(ax, ay, az, bx, by, bz):
        return math.nan
    if min(az, bz) >= geometry[6]:
        return math.inf
    nx, ny, fx0, fy0, dfx, dfy, n = _in_grid(geometry, ax, ay, bx, by, step)
    j = first_below(cells, coarse, fine, nx, ny, fx0, fy0, dfx, dfy, az, bz - az, n)
    if j < 0:
        return math.inf
    if j == 0:
        return 0.0
    return crossing(cells, nx, ny, fx0, fy0, dfx, dfy, az, bz - az, n, j)


@numba.njit(cache=True, nogil=True)
def segment_clear(cells, coarse, fine, geometry, ax, ay, az, bx, by, bz, step, surface):
    """Whether nothing blocks the line ``a -> b`` (see the module docstring)."""
    if not _finite(ax, ay, az, bx, by, bz):
        return False
    if surface and (az > 0.0 or bz > 0.0):
        return False
    if min(az, bz) >= geometry[6]:
        return True
    nx, ny, fx0, fy0, dfx, dfy, n = _in_grid(geometry, ax, ay, bx, by, step)
    return first_below(cells, coarse, fine, nx, ny, fx0, fy0, dfx, dfy, az, bz - az, n) < 0


@numba.njit(cache=True, nogil=True)
def _lines_clear(cells, coarse, fine, geometry, a, b, step, surface, out):
    for p in range(a.shape[0]):
        out[p] = segment_clear(cells, coarse, fine, geometry, a[p, 0], a[p, 1], a[p, 2],
                               b[p, 0], b[p, 1], b[p, 2], step, surface)


@numba.njit(cache=True, nogil=True)
def _segments_hit(cells, coarse, fine, geometry, a, b, step, out):
    for p in range(a.shape[0]):
        out[p] = segment_hit(cells, coarse, fine, geometry, a[p, 0], a[p, 1], a[p, 2],
                             b[p, 0], b[p, 1], b[p, 2], step)


@numba.njit(cache=True, nogil=True)
def _piece_below(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, n, t0, t1):
    """Whether a lattice sample ``t = k / n`` within ``[t0, t1]`` is below the seabed."""
    k = max(math.ceil(t0 * n - 1e-9), 0.0)
    last = min(math.floor(t1 * n + 1e-9), n)
    while k <= last:
        if clearance(cells, nx, ny, fx0, fy0, dfx, dfy, za, dz, k / n) < 0.0:
            return True
        k += 1.0
    return False


@numba.njit(cache=True, nogil=True)
def _pieces_clear(cells, nx, ny, au, av, du, dv, az, dz, n, blocks, level_max, level_min,
                  st0, st1, slv):
    """One segment of :func:`clear_hierarchical` (grid units): True when nothing blocks it."""
    ncx, ncy, levels = nx - 1, ny - 1, blocks.shape[0]
    st0[0], st1[0], slv[0] = 0.0, 1.0, 0
    top = 1
    while top > 0:
        top -= 1
        t0, t1, lv = st0[top], st1[top], slv[top]
        span = t1 - t0
        m = max(math.ceil(max(abs(du), abs(dv)) * (span * (1.0 / blocks[min(lv, levels - 1)]))),
                1.0)
        if lv == levels or top + int(m) > _STACK:  # finest level, or too deep to keep
            if _piece_below(cells, nx, ny, au, av, du, dv, az, dz, n, t0, t1):
                return False
            continue
        mi = int(m)
        for k in range(mi - 1, -1, -1):  # pushed in reverse: handled in order
            e0 = t0 + span * (k / m)
            e1 = t1 if k == mi - 1 else t0 + span * ((k + 1) / m)
            tm = 0.5 * (e0 + e1)
            cell = (min(max(int(av + dv * tm), 0), ncy - 1) * ncx
                    + min(max(int(au + du * tm), 0), ncx - 1))
            z0, z1 = az + dz * e0, az + dz * e1
            if max(z0, z1) < level_min[lv, cell]:
                return False  # certainly under the seabed
            if min(z0, z1) <= level_max[lv, cell]:
                st0[top], st1[top], slv[top] = e0, e1, lv + 1
                top += 1
    return True


@numba.njit(cache=True, nogil=True)
def clear_hierarchical(a, b, cells, geometry, step, blocks, level_max, level_min, surface, out):
    """``out[p]``: segment ``a[p] -> b[p]`` clears the seabed, by the router's window levels.

    ``level_max[l, c]`` / ``level_min[l, c]``: highest / lowest vertex within the window of a
    piece of at most ``blocks[l]`` cells whose midpoint is in cell ``c``
    (:class:`shoal.router.los.LineOfSight`); pieces still open after the last level are
    sampled on the segment's lattice.
    """
    st0, st1, slv = np.empty(_STACK), np.empty(_STACK), np.empty(_STACK, np.int64)
    for p in range(a.shape[0]):
        ax, ay, az, bx, by, bz = a[p, 0], a[p, 1], a[p, 2], b[p, 0], b[p, 1], b[p, 2]
        if not _finite(ax, ay, az, bx, by, bz) or (surface and (az > 0.0 or bz > 0.0)):
            out[p] = False
        elif min(az, bz) > geometry[6]:
            out[p] = True
        else:
            nx, ny, fx0, fy0, dfx, dfy, n = _in_grid(geometry, ax, ay, bx, by, step)
            out[p] = _pieces_clear(cells, nx, ny, fx0, fy0, dfx, dfy, az, bz - az, n, blocks,
                                   level_max, level_min, st0, st1, slv)


# The sensors' and the router's kernels that call the ones above live here too: numba's cache
# notices a change only in the file of the function it compiled, so callers and callees stay
# together.


@numba.njit(cache=True, nogil=True, inline="always")
def beam_row(cells, coarse, fine, geometry, pos, trig, radius, i, beams, max_range, step,
             near, out, echo):
    """Range from agent ``i``'s hull along each beam ``b`` into ``out[i, b]`` (the sonar's row).

    ``echo[i, b]`` is set where the seabed or one of the bodies ``near`` (ids, ``-1`` ends them)
    is within ``max_range``; else ``out`` is left as it is. Inlined into the sonar's lane
    kernel (``shoal.world.sensors.sonar``): after changing it, clear numba's cache.
    """
    ch, sh, cp, sp = trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3]
    px, py, pz, ri = pos[i, 0], pos[i, 1], pos[i, 2], radius[i]
    for b in range(beams.shape[0]):
        bx, by, bz = beams[b, 0], beams[b, 1], beams[b, 2]
        xr = cp * bx - sp * bz
        wx, wy, wz = ch * xr - sh * by, sh * xr + ch * by, sp * bx + cp * bz
        ox, oy, oz = px + wx * ri, py + wy * ri, pz + wz * ri
        scale = max_range / math.sqrt(wx * wx + wy * wy + wz * wz)
        hit = segment_hit(cells, coarse, fine, geometry, ox, oy, oz, ox + wx * scale,
                          oy + wy * scale, oz + wz * scale, step) * max_range
        for m in range(near.shape[0]):
            j = near[m]
            if j < 0:
                break
            ex, ey, ez = pos[j, 0] - px, pos[j, 1] - py, pos[j, 2] - pz
            along = ex * wx + ey * wy + ez * wz
            inside = radius[j] * radius[j] - (ex * ex + ey * ey + ez * ez - along * along)
            if inside >= 0.0 and along > 0.0:
                t = max(along - math.sqrt(inside) - ri, 0.0)
                if t < hit:
                    hit = t
        if hit <= max_range:
            out[i, b] = hit
            echo[i, b] = True


@numba.njit(cache=True, nogil=True)
def detect_pairs(cells, coarse, fine, geometry, pos, emitters, listen, draw, logistic,
            range_scale, width, max_range, step, recv, emit, dist):
    """Detected pairs in receiver-then-emitter order: fills ``recv, emit, dist``; their count."""
    m = 0
    for i in range(pos.shape[0]):
        if not listen[i]:
            continue
        for e in range(emitters.shape[0]):
            j = emitters[e]
            ex, ey, ez = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2]
            d = math.sqrt(ex * ex + ey * ey + ez * ez)
            if not d <= max_range or d <= 1e-9:
                continue
            if logistic:
                p = 1.0 / (1.0 + math.exp(min(max((d - range_scale) / width, -60.0), 60.0)))
            else:
                p = math.exp(-((d / range_scale) ** 2))
            if draw[i, e] < p and segment_clear(cells, coarse, fine, geometry, pos[i, 0],
                                                pos[i, 1], pos[i, 2], pos[j, 0], pos[j, 1],
                                                pos[j, 2], step, True):
                recv[m], emit[m], dist[m] = i, e, d
                m += 1
    return m
