"""Pure, vectorised metric functions: entropy, binning, spatial entropy, range ratio, connectivity.

Everything here takes numpy arrays (or plain sequences) and returns numbers or arrays; nothing
touches the network, the clock or any state. The metric classes in :mod:`.metrics` are thin
wrappers that pick the inputs out of a :class:`~shoal.analyzer.frame.Frame`.

>>> shannon_entropy([5, 5, 5, 5])
2.0
>>> label_entropy(["hold", "hold"])
0.0
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def shannon_entropy(counts: ArrayLike) -> float:
    """``H = -sum p_k log2 p_k`` bits of the distribution proportional to ``counts`` (K,).

    Zero counts contribute nothing; an empty or all-zero histogram has entropy 0.
    """
    c = np.asarray(counts, dtype=np.float64).ravel()
    total = c.sum()
    if total <= 0.0:
        return 0.0
    p = c[c > 0.0] / total
    return float(max(0.0, -(p * np.log2(p)).sum()))


def label_entropy(labels: Sequence[Any] | NDArray[Any]) -> float:
    """Entropy in bits of the empirical distribution of discrete ``labels`` (any hashables)."""
    if len(labels) == 0:
        return 0.0
    arr = np.asarray(labels)
    if arr.dtype == object:  # mixed types: count by Python equality
        counts: dict[Any, int] = {}
        for label in labels:
            counts[label] = counts.get(label, 0) + 1
        return shannon_entropy(list(counts.values()))
    _, counts_arr = np.unique(arr, return_counts=True)
    return shannon_entropy(counts_arr)


def bin_values(values: ArrayLike, *, width: float | None = None, edges: ArrayLike | None = None,
               origin: float = 0.0) -> NDArray[np.int64]:
    """Bin indices of continuous ``values`` (K,): ``floor((v - origin) / width)`` or by ``edges``.

    With ``edges`` (ascending, E,), a value's bin is the number of edges <= it (0..E), so values
    below the first edge share bin 0 and values above the last share bin E.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    if edges is not None:
        e = np.asarray(edges, dtype=np.float64).ravel()
        return np.searchsorted(e, v, side="right").astype(np.int64)
    if width is None or not width > 0.0:
        raise ValueError(f"bin width must be > 0, got {width!r}")
    return np.floor((v - origin) / width).astype(np.int64)


def grid_counts(xy: ArrayLike, origin: ArrayLike, size: ArrayLike,
                cells: tuple[int, ...]) -> NDArray[np.int64]:
    """Histogram of points ``xy`` (K, D) over a regular grid of ``cells`` (D,) cells.

    The grid spans ``origin`` .. ``origin + size`` per axis; points outside are clamped into the
    edge cells. Returns the flattened counts (prod(cells),).
    """
    p = np.asarray(xy, dtype=np.float64)
    d = len(cells)
    p = p.reshape(-1, d)
    o = np.asarray(origin, dtype=np.float64)[:d]
    s = np.asarray(size, dtype=np.float64)[:d]
    c = np.asarray(cells, dtype=np.int64)
    idx = np.floor((p - o) / s * c).astype(np.int64)
    np.clip(idx, 0, c - 1, out=idx)
    flat = np.ravel_multi_index(idx.T, tuple(int(k) for k in c)) if p.shape[0] else idx[:, 0]
    return np.bincount(flat, minlength=int(np.prod(c)))


def spatial_entropy(xy: ArrayLike, origin: ArrayLike, size: ArrayLike,
                    cells: tuple[int, ...]) -> float:
    """Entropy in bits of the occupancy of a grid of ``cells`` by the points ``xy`` (K, D)."""
    return shannon_entropy(grid_counts(xy, origin, size, cells))


def range_ratios(follower_pos: ArrayLike, leader_pos: ArrayLike,
                 specified: ArrayLike) -> NDArray[np.float64]:
    """Actual/specified range of each follower (K,) to its leader: ``|p_f - p_l| / r_f``.

    ``follower_pos`` (K, 3), ``leader_pos`` (K, 3) (each follower's own leader, row by row, or
    (3,) for one leader of all), ``specified`` (K,) or a scalar, > 0.
    """
    f = np.asarray(follower_pos, dtype=np.float64).reshape(-1, 3)
    lead = np.asarray(leader_pos, dtype=np.float64)
    r = np.broadcast_to(np.asarray(specified, dtype=np.float64), (f.shape[0],))
    dist = np.sqrt(((f - lead) ** 2).sum(axis=-1))
    return dist / r


def nearest(points: ArrayLike, targets: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Index of the nearest of ``targets`` (T, 3), T >= 1, for each of ``points`` (K, 3).

    Returns that index (K,) and the distance to it (K,).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    d2 = ((p[:, None, :] - t[None, :, :]) ** 2).sum(axis=-1)
    j = np.argmin(d2, axis=1)
    return j.astype(np.int64), np.sqrt(d2[np.arange(p.shape[0]), j])


def components(n: int, src: ArrayLike, dst: ArrayLike,
               nodes: ArrayLike | None = None) -> tuple[int, NDArray[np.int64]]:
    """Connected components of the undirected graph on ``n`` nodes with edges ``src``—``dst``.

    ``nodes`` (bool (n,) or ids) restricts the graph to those nodes (edges touching others are
    dropped). Returns the number of components and each component's size, largest first.
    """
    s = np.asarray(src, dtype=np.int64).ravel()
    t = np.asarray(dst, dtype=np.int64).ravel()
    keep_nodes = np.ones(n, dtype=bool)
    if nodes is not None:
        sel = np.asarray(nodes)
        keep_nodes = sel.astype(bool) if sel.dtype == bool else np.isin(np.arange(n), sel)
    ok = (s >= 0) & (s < n) & (t >= 0) & (t < n)
    s, t = s[ok], t[ok]
    ok = keep_nodes[s] & keep_nodes[t]
    s, t = s[ok], t[ok]
    ids = np.flatnonzero(keep_nodes)
    m = ids.size
    if m == 0:
        return 0, np.zeros(0, dtype=np.int64)
    if s.size == 0:  # no edges: every node is its own component
        return m, np.ones(m, dtype=np.int64)
    local = np.full(n, -1, dtype=np.int64)
    local[ids] = np.arange(m)
    graph = coo_matrix((np.ones(s.size), (local[s], local[t])), shape=(m, m))
    count, labels = connected_components(graph, directed=False)
    sizes = np.sort(np.bincount(labels, minlength=count))[::-1]
    return int(count), sizes.astype(np.int64)


def connectivity(n: int, src: ArrayLike, dst: ArrayLike,
                 nodes: ArrayLike | None = None) -> tuple[int, float]:
    """``(number of components, largest component / node count)`` of the who-heard-whom graph.

    An empty node set gives ``(0, 0.0)``.
    """
    count, sizes = components(n, src, dst, nodes)
    if count == 0:
        return 0, 0.0
    return count, float(sizes[0] / sizes.sum())
