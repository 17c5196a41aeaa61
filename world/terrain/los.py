"""Line of sight and first terrain hits along many segments at once, against the heightfield.

Every segment ``a -> b`` is sampled at ``n + 1`` points ``t = k / n`` (``k = 0..n``), where
``n = max(1, ceil(horizontal length / step))``, and a sample is *below the seabed* when its z is
strictly less than the bilinear height :meth:`Terrain.height_at` under it. A segment is
blocked when any sample is below the seabed (so an endpoint buried in the seabed blocks too),
or, with ``surface=True``, when any part of it is above sea level (z > 0: acoustic and optical
links do not leave the water).

The work is coarse to fine and vectorised over all segments, with no Python loop per segment:

1. A segment entirely at or above the terrain's highest vertex is clear.
2. The others are compared with the highest and lowest vertex under their bounding box
   (:mod:`shoal.world.terrain.bounds`, constant time per box). A segment whose lower end
   clears the highest vertex is clear; one whose upper end is below the lowest is blocked;
   any other is halved and the halves tested the same way, until the pieces left are no
   longer than one block. A segment known to be blocked drops its remaining pieces.
3. Only the samples of those pieces are evaluated against the bilinear heightfield, in
   batches of at most ``MAX_SAMPLES`` samples (and ``MAX_SEGMENTS`` segments) to bound memory.

The answer is exactly that of sampling every segment in full; the coarse steps only skip
samples that cannot be below the seabed. Segments with a non-finite endpoint are reported
blocked (and as ``nan`` by the hit functions).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from shoal.world.terrain.bounds import seabed_bound
from shoal.world.terrain.heightfield import Terrain

#: Most segments refined together (bounds the pieces held at once).
MAX_SEGMENTS = 1 << 15
#: Most fine samples evaluated in one batch.
MAX_SAMPLES = 1 << 18
#: Bisection iterations used to refine a hit between two samples (step / 2^24).
BISECTIONS = 24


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
        np.clip(fx, 0.0, nx - 1.0, out=fx)
        np.clip(fy, 0.0, ny - 1.0, out=fy)
        z = self.za[owner] + t * self.dz[owner]
        return z - terrain.bilinear_cells(fx, fy), z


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
        first[part] = _refine(terrain, seg.take(part), any_hit)
    return first


def _refine(terrain: Terrain, seg: _Segments, any_hit: bool) -> NDArray[np.intp]:
    """:func:`_first_below` for one batch of segments: bound, halve, and sample what is left.

    Each round bounds the seabed under every piece ``[t0, t1]`` of a segment by the extremes
    over the piece's bounding box of blocks. A piece with no sample, or whose lower end clears
    the highest vertex, is done; one whose upper end is below the lowest vertex has its first
    sample below; the rest are sampled when no longer than a block, else halved. Pieces that
    cannot improve on what is already known for their segment are dropped.
    """
    bound = seabed_bound(terrain)
    ny, nx = terrain.shape
    first = np.full(seg.n.size, _NONE)
    owner = np.arange(seg.n.size)
    t0 = np.zeros(owner.size)
    t1 = np.ones(owner.size)
    while owner.size:
        n = seg.n[owner]
        j0 = np.ceil(t0 * n).astype(np.intp)  # t0, t1 are dyadic: the products are exact
        j1 = np.floor(t1 * n).astype(np.intp)
        keep = (j1 >= j0) & (first[owner] == _NONE if any_hit else j0 < first[owner])
        owner, t0, t1, j0, j1 = owner[keep], t0[keep], t1[keep], j0[keep], j1[keep]
        sx, sy, rx, ry = seg.fx[owner], seg.fy[owner], seg.dfx[owner], seg.dfy[owner]
        fx0 = np.clip(sx + t0 * rx, 0.0, nx - 1.0)
        fx1 = np.clip(sx + t1 * rx, 0.0, nx - 1.0)
        fy0 = np.clip(sy + t0 * ry, 0.0, ny - 1.0)
        fy1 = np.clip(sy + t1 * ry, 0.0, ny - 1.0)
        bi0, bj0 = bound.blocks_of(np.minimum(fx0, fx1), np.minimum(fy0, fy1), (ny, nx))
        bi1, bj1 = bound.blocks_of(np.maximum(fx0, fx1), np.maximum(fy0, fy1), (ny, nx))
        high, low = bound.extremes(bi0, bi1, bj0, bj1)
        za, dz = seg.za[owner], seg.dz[owner]
        z0, z1 = za + t0 * dz, za + t1 * dz
        sunk = np.maximum(z0, z1) < low
        np.minimum.at(first, owner[sunk], j0[sunk])
        open_ = (np.minimum(z0, z1) < high) & ~sunk
        small = open_ & (np.maximum(np.abs(fx1 - fx0), np.abs(fy1 - fy0)) <= bound.block)
        split = open_ & ~small
        # Probe the middle sample of each piece to be halved: finds most blocked segments early.
        probe = (j0[split] + j1[split]) // 2
        clearance, _ = seg.point(terrain, owner[split], probe / n[keep][split])
        below = clearance < 0.0
        np.minimum.at(first, owner[split][below], probe[below])
        _sample(terrain, seg, owner[small], j0[small], j1[small], first, any_hit)
        owner, t0, t1 = owner[split], t0[split], t1[split]
        mid = 0.5 * (t0 + t1)
        owner = np.repeat(owner, 2)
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


def _checked(a: ArrayLike, b: ArrayLike, step: float) -> tuple[NDArray, NDArray, NDArray]:
    a, b = _as_points("a", a), _as_points("b", b)
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of metres, got {step}")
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
    the bilinear height. The sea surface is not an obstacle here.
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
    j, n = first_j[found], seg.n[found]
    hi = j / n
    lo = np.maximum(j - 1, 0) / n
    part = seg.take(found)
    owner = np.arange(found.size)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        clearance, _ = part.point(terrain, owner, mid)
        below = clearance < 0.0
        hi = np.where(below, mid, hi)
        lo = np.where(below, lo, mid)
    t = np.where(j == 0, 0.0, 0.5 * (lo + hi))
    hit[todo[found]] = t
    return hit


def ray_terrain_distance(
    terrain: Terrain,
    origins: ArrayLike,
    dirs: ArrayLike,
    max_range: float | ArrayLike,
    step: float = 1.0,
) -> NDArray[np.float64]:
    """Distance (m) from ``origins (K, 3)`` along ``dirs (K, 3)`` to the seabed -> ``(K,)``.

    ``dirs`` need not be unit length (zero vectors are an error). ``inf`` where the seabed is
    not met within ``max_range`` (a scalar or ``(K,)``); ``0`` for an origin below the seabed.
    """
    origins = _as_points("origins", origins)
    dirs = _as_points("dirs", dirs)
    norm = np.linalg.norm(dirs, axis=1)
    if np.any(norm == 0.0):
        raise ValueError("dirs must be non-zero vectors")
    reach = np.broadcast_to(np.asarray(max_range, dtype=np.float64), norm.shape)
    if np.any(~(reach > 0)):
        raise ValueError("max_range must be positive")
    ends = origins + dirs * (reach / norm)[:, None]
    return segment_terrain_hit(terrain, origins, ends, step) * reach
