"""The numpy definition of line of sight and first hits (the reference of the geometry kernels).

Used only by the tests: :mod:`shoal.world.terrain.geometry` answers every query in the
library; this module computes the same answers with vectorised numpy passes and no numba, so
the tests can check the kernels against an independent implementation.

Every segment ``a -> b`` is sampled at ``n + 1`` points ``t = k / n`` (``k = 0..n``), where
``n = max(1, ceil(horizontal length / step))``, and a sample is *below the seabed* when its z is
strictly less than the bilinear height :meth:`Terrain.height_at` under it. A segment is
blocked when any sample is below the seabed (so an endpoint buried in the seabed blocks too),
or, with ``surface=True``, when any part of it is above sea level (z > 0: acoustic and optical
links do not leave the water).

The work is coarse to fine and vectorised over all segments, with no Python loop per segment:

1. A segment entirely at or above the terrain's highest vertex is clear.
2. The others are compared with the highest vertex under their bounding box
   (:mod:`shoal.world.terrain.bounds`, constant time per box). A segment whose lower end
   clears it is clear; any other has its middle sample probed (which finds most blocked
   segments at once) and is halved, and the halves are tested the same way, until the pieces
   left are no longer than one block (or hold fewer than ``LEAF_SAMPLES`` samples). A segment
   known to be blocked drops its other pieces.
3. Only the samples of those pieces are evaluated against the bilinear heightfield, in
   batches of at most ``MAX_SAMPLES`` samples (and ``MAX_SEGMENTS`` segments) to bound memory.

A batch of segments with few samples in all (``DIRECT_SAMPLES``, e.g. a sensor's rays) skips
step 2 and has all its samples evaluated (``MAX_SAMPLES`` at a time): fewer numpy calls.

The answer is exactly that of sampling every segment in full; the coarse steps only skip
samples that cannot be below the seabed. Segments with a non-finite endpoint are reported
blocked (and as ``nan`` by the hit functions).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reference.seabed_bound import seabed_bound
from shoal.world.terrain.heightfield import Terrain, clamp

#: Most segments refined together (bounds the pieces held at once).
MAX_SEGMENTS = 1 << 15
#: Most fine samples evaluated in one batch (8192 float64 = 64 KiB temporaries stay in cache).
MAX_SAMPLES = 1 << 13
#: Segment batches with at most this many samples in all are sampled in full at once.
DIRECT_SAMPLES = 1 << 16
#: Open pieces with fewer samples than this are sampled rather than halved further (sampling
#: a short piece costs less than bounding its halves).
LEAF_SAMPLES = 16
#: A hit between the last sample above and the first below is refined by a many-way bisection
#: to a bracket of 2^-CROSSING_BITS of a sample step.
CROSSING_BITS = 16


def _ragged(counts: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """For ``counts (P,)``: owner index and index within the owner of each of sum(counts) items."""
    owner = np.repeat(np.arange(counts.size), counts)
    starts = np.cumsum(counts) - counts
    local = np.arange(owner.size) - starts[owner]
    return owner, local


def _batches(counts: NDArray[np.intp], limit: int) -> Iterator[slice]:
    """Consecutive slices of ``counts`` whose sums stay near ``limit`` (at least one item each)."""
    if counts.size == 0:
        return
    cum = np.cumsum(counts)
    cuts = np.searchsorted(cum, np.arange(limit, int(cum[-1]), limit), side="right")
    edges = np.unique(np.concatenate([[0], cuts, [counts.size]]))
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        if hi > lo:
            yield slice(int(lo), int(hi))


@dataclass(frozen=True)
class _Segments:
    """Segments in grid units: start ``fx, fy``, run ``dfx, dfy``, height ``za``, rise ``dz``."""

    fx: NDArray[np.float64]
    fy: NDArray[np.float64]
    dfx: NDArray[np.float64]
    dfy: NDArray[np.float64]
    za: NDArray[np.float64]
    dz: NDArray[np.float64]
    n: NDArray[np.intp]  # samples t = k / n, k = 0..n

    @classmethod
    def build(cls, terrain: Terrain, a: NDArray, b: NDArray, step: float) -> _Segments:
        (x0, y0), (dx, dy) = terrain.origin, terrain.spacing
        run_x, run_y = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
        n = np.maximum(1, np.ceil(np.hypot(run_x, run_y) / step)).astype(np.intp)
        return cls(
            (a[:, 0] - x0) / dx, (a[:, 1] - y0) / dy, run_x / dx, run_y / dy,
            a[:, 2], b[:, 2] - a[:, 2], n,
        )  # fmt: skip

    def take(self, index: NDArray[np.intp] | slice) -> _Segments:
        return _Segments(*(getattr(self, f)[index] for f in _SEGMENT_FIELDS))

    def point(
        self, terrain: Terrain, owner: NDArray[np.intp], t: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Clearance above the seabed (negative below) and z at fractions ``t`` of ``owner``."""
        ny, nx = terrain.shape
        fx = self.fx[owner] + t * self.dfx[owner]
        fy = self.fy[owner] + t * self.dfy[owner]
        z = self.za[owner] + t * self.dz[owner]
        return z - terrain.bilinear_cells(clamp(fx, nx - 1.0), clamp(fy, ny - 1.0)), z


_SEGMENT_FIELDS = ("fx", "fy", "dfx", "dfy", "za", "dz", "n")


_NONE = np.iinfo(np.intp).max


def _first_below(terrain: Terrain, seg: _Segments, any_hit: bool) -> NDArray[np.intp]:
    """Index ``j`` of the first sample below the seabed per segment, ``_NONE`` where none.

    With ``any_hit`` the index found is some sample below (not necessarily the first): enough
    to know the segment is blocked, and cheaper.
    """
    first = np.full(seg.n.size, _NONE)
    for lo in range(0, seg.n.size, MAX_SEGMENTS):
        part = slice(lo, min(lo + MAX_SEGMENTS, seg.n.size))
        batch = seg.take(part)
        if int(batch.n.sum()) + batch.n.size <= DIRECT_SAMPLES:
            first[part] = _sample_all(terrain, batch)
        else:
            first[part] = _refine(terrain, batch, any_hit)
    return first


def _sample_all(terrain: Terrain, seg: _Segments) -> NDArray[np.intp]:
    """:func:`_first_below` by evaluating every sample (cheapest for few samples in all).

    Segments sorted by sample count are taken in chunks as a rectangle ``(rows, width)`` of
    at most ``MAX_SAMPLES`` samples; a shorter segment repeats its end point to fill its row.
    Broadcasting instead of gathering keeps the number of numpy calls per chunk small.
    """
    ny, nx = terrain.shape
    first = np.full(seg.n.size, _NONE)
    order = np.argsort(seg.n, kind="stable")
    counts = seg.n[order] + 1
    start = 0
    while start < order.size:
        rows = np.arange(1, order.size - start + 1)
        fits = int(np.searchsorted(rows * counts[start:], MAX_SAMPLES, side="right"))
        end = start + max(1, fits)
        idx = order[start:end]
        n = seg.n[idx][:, None]
        k = np.minimum(np.arange(int(counts[end - 1]))[None, :], n)
        t = k / n
        fx = clamp(seg.fx[idx][:, None] + t * seg.dfx[idx][:, None], nx - 1.0)
        fy = clamp(seg.fy[idx][:, None] + t * seg.dfy[idx][:, None], ny - 1.0)
        z = seg.za[idx][:, None] + t * seg.dz[idx][:, None]
        below = z < terrain.bilinear_cells(fx, fy)
        first[idx] = np.where(below.any(axis=1), below.argmax(axis=1), _NONE)
        start = end
    return first


def _refine(terrain: Terrain, seg: _Segments, any_hit: bool) -> NDArray[np.intp]:
    """:func:`_first_below` for one batch of segments: bound, halve, and sample what is left.

    Each round bounds the seabed under every piece ``[t0, t1]`` of a segment by the highest
    vertex in the piece's bounding box of blocks. A piece with no sample, or whose lower end
    clears the bound, is done; the rest are sampled when no longer than a block or holding fewer
    than ``LEAF_SAMPLES`` samples, else probed at their middle sample and halved. Pieces that
    cannot improve on what is already known for their segment are dropped.
    """
    bound = seabed_bound(terrain)
    ny, nx = terrain.shape
    # Segments in block units (scaling by a power of two is exact) and their longest run.
    per_block = 1.0 / bound.block
    bx, bdx = seg.fx * per_block, seg.dfx * per_block
    by, bdy = seg.fy * per_block, seg.dfy * per_block
    span = np.maximum(np.abs(bdx), np.abs(bdy))
    last_bi, last_bj = (nx - 2) // bound.block, (ny - 2) // bound.block
    first = np.full(seg.n.size, _NONE)
    owner = np.arange(seg.n.size)
    t0 = np.zeros(owner.size)
    t1 = np.ones(owner.size)
    while owner.size:
        n = seg.n[owner]
        j0 = np.ceil(t0 * n).astype(np.intp)  # t0, t1 are dyadic: the products are exact
        j1 = np.floor(t1 * n).astype(np.intp)
        keep = (j1 >= j0) & (first[owner] == _NONE if any_hit else j0 < first[owner])
        owner, t0, t1, j0, j1, n = (v[keep] for v in (owner, t0, t1, j0, j1, n))
        # Blocks under the piece's bounding box (the cell of a clamped point is in them).
        xs, xr, ys, yr = bx[owner], bdx[owner], by[owner], bdy[owner]
        xa, xb, ya, yb = xs + t0 * xr, xs + t1 * xr, ys + t0 * yr, ys + t1 * yr
        bi0 = np.clip(np.minimum(xa, xb).astype(np.intp), 0, last_bi)
        bi1 = np.clip(np.maximum(xa, xb).astype(np.intp), 0, last_bi)
        bj0 = np.clip(np.minimum(ya, yb).astype(np.intp), 0, last_bj)
        bj1 = np.clip(np.maximum(ya, yb).astype(np.intp), 0, last_bj)
        za, dz = seg.za[owner], seg.dz[owner]
        open_ = za + np.minimum(t0 * dz, t1 * dz) < bound.highest(bi0, bi1, bj0, bj1)
        small = open_ & ((span[owner] * (t1 - t0) <= 1.0) | (j1 - j0 < LEAF_SAMPLES))
        split = open_ & ~small
        # Probe the middle sample of each piece to be halved: finds most blocked segments early.
        probe = (j0[split] + j1[split]) // 2
        halved = owner[split]
        clearance, _ = seg.point(terrain, halved, probe / n[split])
        below = clearance < 0.0
        np.minimum.at(first, halved[below], probe[below])
        _sample(terrain, seg, owner[small], j0[small], j1[small], first, any_hit)
        t0, t1 = t0[split], t1[split]
        mid = 0.5 * (t0 + t1)
        owner = np.repeat(halved, 2)
        t0, t1 = np.column_stack([t0, mid]).ravel(), np.column_stack([mid, t1]).ravel()
    return first


def _sample(
    terrain: Terrain,
    seg: _Segments,
    owner: NDArray[np.intp],
    j0: NDArray[np.intp],
    j1: NDArray[np.intp],
    first: NDArray[np.intp],
    any_hit: bool,
) -> None:
    """Evaluate samples ``j0..j1`` of pieces of segments ``owner``; lower ``first`` in place."""
    count = j1 - j0 + 1
    for part in _batches(count, MAX_SAMPLES):
        o, a, c = owner[part], j0[part], count[part]
        keep = first[o] == _NONE if any_hit else a < first[o]  # drop pointless pieces
        o, a, c = o[keep], a[keep], c[keep]
        piece, local = _ragged(c)
        s = o[piece]
        j = a[piece] + local
        clearance, _ = seg.point(terrain, s, j / seg.n[s])
        below = clearance < 0.0
        np.minimum.at(first, s[below], j[below])


def _as_points(name: str, value: ArrayLike) -> NDArray[np.float64]:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (K, 3), got {array.shape}")
    return array


def _pair_of_points(a: ArrayLike, b: ArrayLike, step: float) -> tuple[NDArray, NDArray]:
    a, b = _as_points("a", a), _as_points("b", b)
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of metres, got {step}")
    return a, b


def _checked(a: ArrayLike, b: ArrayLike, step: float) -> tuple[NDArray, NDArray, NDArray]:
    a, b = _pair_of_points(a, b, step)
    finite = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    return a, b, finite


def line_of_sight(
    terrain: Terrain, a: ArrayLike, b: ArrayLike, step: float = 1.0, surface: bool = True
) -> NDArray[np.bool_]:
    """For segments ``a (K, 3) -> b (K, 3)``: ``(K,)`` True where nothing blocks the line.

    Blocked by the seabed (a sample every ``step`` metres horizontally is below the bilinear
    height) or, with ``surface``, by leaving the water (an endpoint above z = 0).
    """
    a, b, visible = _checked(a, b, step)
    if surface:
        visible &= (a[:, 2] <= 0.0) & (b[:, 2] <= 0.0)
    low = np.minimum(a[:, 2], b[:, 2])
    todo = np.flatnonzero(visible & (low < terrain.max_height))
    if todo.size:
        seg = _Segments.build(terrain, a[todo], b[todo], step)
        visible[todo[_first_below(terrain, seg, any_hit=True) != _NONE]] = False
    return visible


def segment_terrain_hit(
    terrain: Terrain, a: ArrayLike, b: ArrayLike, step: float = 1.0
) -> NDArray[np.float64]:
    """First fraction ``t`` in [0, 1] along each segment ``a -> b`` where it meets the seabed.

    ``(K,)``: ``inf`` where no sample is below the seabed, ``0`` where ``a`` is below it, else
    the crossing between the last sample above and the first below, refined by bisection on
    the bilinear height. ``nan`` for a non-finite endpoint. The sea surface is not an obstacle.
    """
    a, b, finite = _checked(a, b, step)
    hit = np.full(a.shape[0], np.inf)
    hit[~finite] = np.nan
    low = np.minimum(a[:, 2], b[:, 2])
    todo = np.flatnonzero(finite & (low < terrain.max_height))
    if todo.size == 0:
        return hit
    seg = _Segments.build(terrain, a[todo], b[todo], step)
    first_j = _first_below(terrain, seg, any_hit=False)
    found = np.flatnonzero(first_j != _NONE)
    if found.size == 0:
        return hit
    j = first_j[found]
    t = np.zeros(found.size)
    inside = np.flatnonzero(j > 0)
    if inside.size:
        t[inside] = _crossing(terrain, seg.take(found[inside]), j[inside])
    hit[todo[found]] = t
    return hit


def _crossing(terrain: Terrain, seg: _Segments, j: NDArray[np.intp]) -> NDArray[np.float64]:
    """Where each segment crosses the seabed between sample ``j - 1`` (above) and ``j`` (below).

    A many-way bisection: each round evaluates ``split`` (4..64) evenly spaced points of the
    bracket at once and keeps the part before the first point below the seabed; once the
    bracket is 2^-CROSSING_BITS (~1.5e-5) of a sample step the crossing is interpolated linearly.
    """
    ny, nx = terrain.shape
    sx, rx, sy, ry = (v[:, None] for v in (seg.fx, seg.dfx, seg.fy, seg.dfy))
    za, dz = seg.za[:, None], seg.dz[:, None]

    def clearance(t: NDArray[np.float64]) -> NDArray[np.float64]:
        fx = clamp(sx + t * rx, nx - 1.0)
        fy = clamp(sy + t * ry, ny - 1.0)
        return za + t * dz - terrain.bilinear_cells(fx, fy)

    rows = np.arange(j.size)
    lo = (j - 1) / seg.n
    width = 1.0 / seg.n
    c_lo = clearance(lo[:, None])[:, 0]
    c_hi = np.zeros(j.size)
    # Few hits: many points per round and few rounds (numpy calls); many hits: the reverse.
    bits = int(np.clip(np.log2(max(1, MAX_SAMPLES // j.size)), 2, 6))
    split = 1 << bits
    frac = np.arange(1, split + 1) / split
    for _ in range(-(-CROSSING_BITS // bits)):
        c = clearance(lo[:, None] + width[:, None] * frac)
        below = c < 0.0
        below[:, -1] = True  # the bracket's end is below by construction
        m = below.argmax(axis=1)
        c_hi = c[rows, m]
        c_lo = np.where(m > 0, c[rows, np.maximum(m - 1, 0)], c_lo)
        lo = lo + width * (m / split)
        width = width / split
    share = np.clip(c_lo / np.maximum(c_lo - c_hi, 1e-300), 0.0, 1.0)
    return lo + width * share
