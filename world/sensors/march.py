"""Compiled heightfield queries for the sensors: first seabed hits along rays, line of sight.

The same definitions as :mod:`shoal.world.terrain.los`, one segment at a time in a numba
kernel instead of vectorised numpy passes. A segment ``a -> b`` is sampled at ``t = k / n``,
``k = 0..n``, ``n = max(1, ceil(horizontal length / step))``; a sample is below the seabed when
its z is strictly below the bilinear height under it (coordinates clamped to the grid). Line of
sight is blocked by any sample below (or, with ``surface``, by an endpoint above z = 0); a
ray's hit is the crossing between the last sample above and the first below, found by
halving the bracket to 1/16 of a cell and then false position (Illinois) to within 1e-10 m.

Runs of samples are skipped when their lowest z clears the highest vertex of the blocks of
cells under them (two levels: ``COARSE`` and ``FINE`` cells a side), so only samples near the
seabed are evaluated; the answer is that of evaluating every sample. The bilinear height uses
the terrain's per-cell coefficients (``c0 + tx (c1 + ty c3) + ty c2``), the form
:meth:`Terrain.bilinear_cells` evaluates, so both agree to the last bit. Sonar and signal call
:func:`segment_hit` and :func:`segment_clear` from inside their own kernels, per ray and per
pair; tests/test_sensors_kernels.py checks both against ``shoal.world.terrain``.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray
from shoal.world.sensors.warmup import kernel_array
from shoal.world.terrain import Terrain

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


@dataclass(frozen=True, eq=False)
class Tables:
    """A terrain in the kernels' layout: coefficients ``(ny*nx, 4)`` and block maxima."""

    cells: NDArray[np.float64]
    coarse: NDArray[np.float64]  # (nby, nbx) highest vertex of each COARSE block
    fine: NDArray[np.float64]  # (nby, nbx) highest vertex of each FINE block
    geometry: NDArray[np.float64]  # x0, y0, dx, dy, nx, ny, max_height


def _cell_coefficients(h: NDArray[np.float64]) -> NDArray[np.float64]:
    """``h00, h10 - h00, h01 - h00, h11 - h10 - h01 + h00`` per vertex; far edges degenerate."""
    ny, nx = h.shape
    c = np.zeros((ny, nx, 4))
    c[..., 0] = h
    c[:, :-1, 1] = h[:, 1:] - h[:, :-1]
    c[:-1, :, 2] = h[1:, :] - h[:-1, :]
    c[:-1, :-1, 3] = h[1:, 1:] - h[1:, :-1] - h[:-1, 1:] + h[:-1, :-1]
    return np.ascontiguousarray(c.reshape(ny * nx, 4))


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
        found = Tables(_cell_coefficients(h), _block_maxima(h, COARSE), _block_maxima(h, FINE),
                       geometry)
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


@numba.njit(cache=True, nogil=True)
def segment_hit(cells, coarse, fine, geometry, ax, ay, az, bx, by, bz, step):
    """First fraction in [0, 1] where ``a -> b`` meets the seabed; ``inf`` none, ``nan`` bad."""
    if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
            and math.isfinite(bx) and math.isfinite(by) and math.isfinite(bz)):
        return math.nan
    if min(az, bz) >= geometry[6]:
        return math.inf
    x0, y0, dx, dy = geometry[0], geometry[1], geometry[2], geometry[3]
    nx, ny = int(geometry[4]), int(geometry[5])
    run_x, run_y = bx - ax, by - ay
    n = max(1, int(math.ceil(math.hypot(run_x, run_y) / step)))
    fx0, fy0, dfx, dfy = (ax - x0) / dx, (ay - y0) / dy, run_x / dx, run_y / dy
    j = first_below(cells, coarse, fine, nx, ny, fx0, fy0, dfx, dfy, az, bz - az, n)
    if j < 0:
        return math.inf
    if j == 0:
        return 0.0
    return crossing(cells, nx, ny, fx0, fy0, dfx, dfy, az, bz - az, n, j)


@numba.njit(cache=True, nogil=True)
def segment_clear(cells, coarse, fine, geometry, ax, ay, az, bx, by, bz, step, surface):
    """Whether nothing blocks the line ``a -> b`` (see the module docstring)."""
    if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
            and math.isfinite(bx) and math.isfinite(by) and math.isfinite(bz)):
        return False
    if surface and (az > 0.0 or bz > 0.0):
        return False
    if min(az, bz) >= geometry[6]:
        return True
    x0, y0, dx, dy = geometry[0], geometry[1], geometry[2], geometry[3]
    nx, ny = int(geometry[4]), int(geometry[5])
    run_x, run_y = bx - ax, by - ay
    n = max(1, int(math.ceil(math.hypot(run_x, run_y) / step)))
    fx0, fy0, dfx, dfy = (ax - x0) / dx, (ay - y0) / dy, run_x / dx, run_y / dy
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


# The sensors' kernels that call the ones above live here too: numba's cache notices a
# change only in the file of the function it compiled, so callers and callees stay together.


@numba.njit(cache=True, nogil=True)
def sonar_ranges(cells, coarse, fine, geometry, pos, trig, radius, rows, beams,
                  max_range, step, near, out, echo):
    """Range from the hull of agent ``rows[q] = i`` along beam ``b`` into ``out[i, b]``.

    ``echo[i, b]`` is set where something is within ``max_range`` (else ``out`` is left as is).
    """
    for q in range(rows.shape[0]):
        i = rows[q]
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
            for m in range(near.shape[1]):
                j = near[q, m]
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


def _points(value: NDArray) -> NDArray[np.float64]:
    return kernel_array(np.reshape(value, (-1, 3)))


def lines_clear(terrain: Terrain, a: NDArray, b: NDArray, step: float,
                surface: bool = True) -> NDArray[np.bool_]:
    """``(K,)`` True where nothing blocks ``a (K, 3) -> b (K, 3)``; as ``line_of_sight``."""
    t = tables(terrain)
    a, b = _points(a), _points(b)
    out = np.empty(a.shape[0], dtype=np.bool_)
    _lines_clear(t.cells, t.coarse, t.fine, t.geometry, a, b, float(step), bool(surface), out)
    return out


def segments_hit(terrain: Terrain, a: NDArray, b: NDArray, step: float) -> NDArray[np.float64]:
    """``(K,)`` first hit fraction along ``a -> b``; as ``segment_terrain_hit``."""
    t = tables(terrain)
    a, b = _points(a), _points(b)
    out = np.empty(a.shape[0])
    _segments_hit(t.cells, t.coarse, t.fine, t.geometry, a, b, float(step), out)
    return out
