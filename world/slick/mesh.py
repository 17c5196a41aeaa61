"""The slick mesh's state and its bookkeeping: nodes, springs, joining oil, thickness queries.

:class:`SlickState` holds fixed-capacity arrays (M node slots, L = M × ``max_links`` spring
slots) so that a step never reallocates; inactive slots are reused. The physics of the mesh is
in :mod:`shoal.world.slick`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from shoal.world.slots import ActiveSlots


class MeshParameters(Protocol):
    """What the mesh's bookkeeping reads of the slick's parameters (``SlickModel`` has them).

    Named here, not imported, so the mesh does not depend on the physics built on it.
    """

    capacity: int
    max_links: int
    link_radius: float
    merge_distance: float

    @property
    def active(self) -> bool: ...


ARRAY_FIELDS = (
    "node_pos", "node_vel", "node_volume", "node_radius", "node_active",
    "spring_nodes", "spring_length0", "spring_active",
)


@dataclass(frozen=True)
class SlickState(ActiveSlots):
    """The surface slick as fixed-capacity node and spring arrays.

    ``node_pos (M, 2)`` m, ``node_vel (M, 2)`` m/s, ``node_volume (M,)`` m³, ``node_radius
    (M,)`` m, ``node_active (M,)`` bool; springs ``spring_nodes (L, 2)`` node indices,
    ``spring_length0 (L,)`` m (length when made), ``spring_active (L,)`` bool; ``time`` s;
    ``lag`` s since the mesh last moved; running totals ``joined_volume``,
    ``evaporated_volume``, ``recovered_volume`` (skimmed) and ``dispersed_volume`` (m³; the
    last two by :mod:`shoal.world.slick.response`).
    """

    node_pos: np.ndarray
    node_vel: np.ndarray
    node_volume: np.ndarray
    node_radius: np.ndarray
    node_active: np.ndarray
    spring_nodes: np.ndarray
    spring_length0: np.ndarray
    spring_active: np.ndarray
    time: float = 0.0
    lag: float = 0.0
    joined_volume: float = 0.0
    evaporated_volume: float = 0.0
    recovered_volume: float = 0.0
    dispersed_volume: float = 0.0
    POSITIONS = "node_pos"
    ACTIVE = "node_active"

    @property
    def spring_count(self) -> int:
        return int(np.count_nonzero(self.spring_active))

    def arrays_copy(self) -> dict[str, np.ndarray]:
        """Copies of every array field, for building the next state without mutating this one."""
        return {name: getattr(self, name).copy() for name in ARRAY_FIELDS}


def initial_slick(sm: MeshParameters) -> SlickState:
    """An empty slick with ``sm.capacity`` node slots (none when disabled)."""
    m = sm.capacity if sm.active else 0
    springs = m * sm.max_links
    return SlickState(
        node_pos=np.zeros((m, 2)),
        node_vel=np.zeros((m, 2)),
        node_volume=np.zeros(m),
        node_radius=np.zeros(m),
        node_active=np.zeros(m, dtype=bool),
        spring_nodes=np.zeros((springs, 2), dtype=np.int32),
        spring_length0=np.zeros(springs),
        spring_active=np.zeros(springs, dtype=bool),
    )


def _nearest(pos: np.ndarray, idx: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest active node (slot index) to each point ``xy (S, 2)`` and the distance."""
    if idx.size > 256 and xy.shape[0] > 8:
        dist, k = cKDTree(pos[idx]).query(xy)
        return idx[k], dist
    d = xy[:, None, :] - pos[idx][None, :, :]
    dist2 = np.einsum("ijk,ijk->ij", d, d)
    k = np.argmin(dist2, axis=1)
    return idx[k], np.sqrt(dist2[np.arange(xy.shape[0]), k])


def join_oil(
    sm: MeshParameters,
    arrays: dict[str, np.ndarray],
    xy: np.ndarray,
    volume: np.ndarray,
    drift: Callable[[np.ndarray], np.ndarray],
) -> float:
    """Add surfaced oil ``xy (S, 2)``, ``volume (S,)`` to the mesh in ``arrays`` (in place).

    Oil landing within a node's radius plus ``merge_distance`` joins that node, which moves to
    the volume-weighted centre of the two (the first moment is conserved). The rest is
    grouped (each group: the points within ``merge_distance`` of its first point) into new
    nodes at the group's volume-weighted centre, moving with ``drift(xy)`` and linked to their
    neighbours; groups beyond the capacity join the nearest node. Returns the volume added.
    """
    active = arrays["node_active"]
    pos, radius, vol = arrays["node_pos"], arrays["node_radius"], arrays["node_volume"]
    idx = np.flatnonzero(active)
    pending = np.arange(xy.shape[0])
    if idx.size:
        node, dist = _nearest(pos, idx, xy)
        merge = dist <= radius[node] + sm.merge_distance
        _merge_into(pos, vol, node[merge], xy[merge], volume[merge])
        pending = pending[~merge]
    if pending.size == 0:
        return float(np.sum(volume))
    group = _groups(xy[pending], sm.merge_distance)
    n_groups = int(group.max()) + 1
    group_volume = np.bincount(group, weights=volume[pending], minlength=n_groups)
    centre = np.column_stack([
        np.bincount(group, weights=volume[pending] * xy[pending, axis], minlength=n_groups)
        for axis in (0, 1)
    ]) / group_volume[:, None]
    free = np.flatnonzero(~active)
    made = min(n_groups, free.size)
    slots = free[:made]
    pos[slots] = centre[:made]
    arrays["node_vel"][slots] = drift(centre[:made])
    vol[slots] = group_volume[:made]
    radius[slots] = (3.0 * group_volume[:made] / (4.0 * math.pi)) ** (1.0 / 3.0)
    active[slots] = True
    if made < n_groups:  # the mesh is full: the rest joins the nearest node
        node, _ = _nearest(pos, np.flatnonzero(active), centre[made:])
        _merge_into(pos, vol, node, centre[made:], group_volume[made:])
    _link(sm, arrays, slots)
    return float(np.sum(volume))


def _merge_into(
    pos: np.ndarray, vol: np.ndarray, node: np.ndarray, xy: np.ndarray, volume: np.ndarray
) -> None:
    """Add oil ``xy (S, 2)``, ``volume (S,)`` to the nodes ``node (S,)``, in place.

    Each node moves to the volume-weighted centre of its oil and the new oil, so the slick's
    first moment (and with it the centroid) is what the oil brought; adding volume at a fixed
    node would pull a long streak onto its first landing point.
    """
    if node.size == 0:
        return
    n = vol.shape[0]
    added = np.bincount(node, weights=volume, minlength=n)
    moment = np.column_stack([np.bincount(node, weights=volume * xy[:, axis], minlength=n)
                              for axis in (0, 1)])
    hit = np.flatnonzero(added)
    total = vol[hit] + added[hit]
    pos[hit] = (pos[hit] * vol[hit, None] + moment[hit]) / total[:, None]
    vol[hit] = total


def _groups(xy: np.ndarray, reach: float) -> np.ndarray:
    """Group label per point ``(S,)``.

    In order, an ungrouped point starts a group that takes every ungrouped point within
    ``reach`` of it.
    """
    label = np.full(xy.shape[0], -1, dtype=np.int64)
    if xy.shape[0] == 1 or reach <= 0.0:
        return np.arange(xy.shape[0])
    neighbours = cKDTree(xy).query_ball_point(xy, r=reach)
    n = 0
    for i, near in enumerate(neighbours):
        if label[i] >= 0:
            continue
        near = np.asarray(near, dtype=np.int64)
        label[near[label[near] < 0]] = n
        n += 1
    return label


def _link(sm: MeshParameters, arrays: dict[str, np.ndarray], new: np.ndarray) -> None:
    """Springs from each new node to up to ``max_links`` nearest nodes within ``link_radius``.

    Partners are older nodes or new nodes made before it in this step, so no pair is linked
    twice.
    """
    everyone = np.flatnonzero(arrays["node_active"])
    if sm.max_links == 0 or new.size == 0 or everyone.size < 2 or sm.link_radius <= 0.0:
        return
    pos = arrays["node_pos"]
    k = min(sm.max_links + 1, everyone.size)
    if new.size * everyone.size <= 50_000:  # a few new nodes: brute force beats a tree
        gap = pos[new][:, None, :] - pos[everyone][None, :, :]
        all_dist = np.sqrt(np.einsum("ijk,ijk->ij", gap, gap))
        near = np.argsort(all_dist, axis=1, kind="stable")[:, :k]
        dist = np.take_along_axis(all_dist, near, axis=1)
        dist[dist > sm.link_radius] = np.inf
    else:
        dist, near = cKDTree(pos[everyone]).query(pos[new], k=k,
                                                  distance_upper_bound=sm.link_radius)
        dist, near = dist.reshape(new.size, k), near.reshape(new.size, k)
    found = np.isfinite(dist)
    other = np.where(found, everyone[np.minimum(near, everyone.size - 1)], -1)
    rank = np.full(pos.shape[0], -1)
    rank[new] = np.arange(new.size)
    this = np.repeat(new[:, None], k, axis=1)
    ok = found & (other != this) & ((rank[np.maximum(other, 0)] < 0)
                                    | (rank[np.maximum(other, 0)] < rank[this]))
    ok &= np.cumsum(ok, axis=1) <= sm.max_links
    a, b, length = this[ok], other[ok], dist[ok]
    free = np.flatnonzero(~arrays["spring_active"])[: a.size]
    count = free.size
    arrays["spring_nodes"][free, 0] = a[:count]
    arrays["spring_nodes"][free, 1] = b[:count]
    arrays["spring_length0"][free] = length[:count]
    arrays["spring_active"][free] = True


def lens(volume: np.ndarray, radius: np.ndarray, dist2: np.ndarray) -> np.ndarray:
    """Thickness of lens-shaped patches at squared distances ``dist2`` from their centres."""
    r2 = np.maximum(radius * radius, 1e-300)
    return np.where(dist2 < r2, 2.0 * volume / (math.pi * r2) * (1.0 - dist2 / r2), 0.0)


def node_thickness(state: SlickState, xy: np.ndarray) -> np.ndarray:
    """Summed lens thickness (m) of the active nodes at ``xy (K, 2)``, ``(K,)``."""
    out = np.zeros(xy.shape[0])
    tree, slots = state.tree()
    if tree is None or xy.shape[0] == 0:
        return out
    volume, radius = state.node_volume[slots], state.node_radius[slots]
    if slots.size * xy.shape[0] <= 200_000:
        d = xy[:, None, :] - state.node_pos[slots][None, :, :]
        return lens(volume[None, :], radius[None, :], np.einsum("ijk,ijk->ij", d, d)).sum(axis=1)
    pairs = cKDTree(xy).sparse_distance_matrix(tree, float(radius.max()), output_type="ndarray")
    if pairs.size == 0:
        return out
    j = pairs["j"]
    h = lens(volume[j], radius[j], pairs["v"] ** 2)
    return np.bincount(pairs["i"], weights=h, minlength=xy.shape[0])
