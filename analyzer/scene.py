"""What the viewer draws, as arrays: terrain colours, agent colours, signal and link segments.

Pure functions of frames and the terrain (no rerun calls here), so they are testable and cheap:
:mod:`.viewer` turns their output into rerun columns.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.analyzer.frame import Frame

# deep water -> shallow -> sand -> land, RGB at normalised depth stops 0 (deepest) .. 1 (top)
_TERRAIN_STOPS = np.array([0.0, 0.45, 0.8, 0.97, 1.0])
_TERRAIN_RGB = np.array([[12, 28, 84], [24, 98, 150], [86, 168, 160], [210, 196, 140],
                         [96, 140, 60]], dtype=np.float64)
KIND_RGB = np.array([[255, 140, 0], [40, 200, 255], [220, 60, 200], [120, 230, 80],
                     [250, 230, 60], [255, 90, 90]], dtype=np.uint8)
"""Colour of agent kind k: ``KIND_RGB[k % len]`` (the first kind, e.g. the Explorer, orange)."""
DEAD_RGB = np.array([110, 110, 110], dtype=np.uint8)


def depth_colors(z: NDArray[np.float64]) -> NDArray[np.uint8]:
    """RGBA (K, 4) per vertex height ``z`` (K,): dark blue in the deeps to sand near the top."""
    z = np.asarray(z, dtype=np.float64)
    lo, hi = float(z.min()), float(z.max())
    t = (z - lo) / (hi - lo) if hi > lo else np.full(z.shape, 0.5)
    rgb = np.column_stack([np.interp(t, _TERRAIN_STOPS, _TERRAIN_RGB[:, c]) for c in range(3)])
    out = np.full((z.size, 4), 255, dtype=np.uint8)
    out[:, :3] = np.round(rgb).astype(np.uint8)
    return out


def terrain_mesh(msg: dict[str, Any]) -> tuple[NDArray[np.float64], NDArray[np.int32],
                                               NDArray[np.uint8]]:
    """Vertices (V,3), CCW triangles (T,3) and depth colours (V,4) of a ``terrain`` message."""
    from shoal.world.terrain import Terrain

    nx, ny = int(msg["nx"]), int(msg["ny"])
    heights = np.frombuffer(msg["heights"], "<f8").reshape(ny, nx)
    terrain = Terrain(heights, tuple(msg["origin"]), tuple(msg["spacing"]), source="world/terrain")
    vertices, triangles = terrain.to_mesh()
    return vertices, triangles, depth_colors(vertices[:, 2])


def agent_colors(frame: Frame) -> NDArray[np.uint8]:
    """RGB (N, 3): the kind's colour, grey when dead."""
    rgb = KIND_RGB[frame.kind.astype(np.int64) % len(KIND_RGB)].copy()
    rgb[~frame.alive] = DEAD_RGB
    return rgb


def slick_colors(thickness: NDArray[np.float64]) -> NDArray[np.uint8]:
    """RGB (M, 3) of slick nodes: brown, darker where thicker (relative to the thickest)."""
    t = np.asarray(thickness, dtype=np.float64)
    top = float(t.max()) if t.size else 0.0
    s = t / top if top > 0 else np.zeros_like(t)
    light, dark = np.array([200.0, 160.0, 90.0]), np.array([40.0, 25.0, 10.0])
    return np.round(light + (dark - light) * s[:, None]).astype(np.uint8)


def signal_segments(frame: Frame, listeners: NDArray[np.bool_], max_range: float,
                    terrain: Any = None, step: float = 1.0) -> NDArray[np.float64]:
    """Segments (S, 2, 3) from every alive emitter to every alive listener that can hear it.

    A listener (an agent whose kind carries the signal sensor) hears an emitter within
    ``max_range`` and, when ``terrain`` is given, with a clear line of sight (the world's own
    test). The world's detection also draws a distance-dependent chance; this shows the lines
    that are possible, not each tick's draws.
    """
    emitters = np.flatnonzero(frame.emitting & frame.alive)
    ears = np.flatnonzero(listeners[: frame.n] & frame.alive)
    if emitters.size == 0 or ears.size == 0:
        return np.zeros((0, 2, 3))
    e, r = np.meshgrid(emitters, ears, indexing="ij")
    e, r = e.ravel(), r.ravel()
    keep = e != r
    e, r = e[keep], r[keep]
    a, b = frame.pos[e], frame.pos[r]
    near = np.einsum("ij,ij->i", b - a, b - a) <= max_range * max_range
    a, b = a[near], b[near]
    if terrain is not None and a.shape[0]:
        from shoal.world.terrain import line_of_sight

        seen = line_of_sight(terrain, a, b, step=step, surface=True)
        a, b = a[seen], b[seen]
    return np.stack([a, b], axis=1)


def link_segments(frame: Frame, src: NDArray[np.int32], dst: NDArray[np.int32]
                  ) -> NDArray[np.float64]:
    """Segments (L, 2, 3) between the positions of delivered links' ends at ``frame``."""
    ok = (src >= 0) & (src < frame.n) & (dst >= 0) & (dst < frame.n) & (src != dst)
    s, d = src[ok], dst[ok]
    return np.stack([frame.pos[s], frame.pos[d]], axis=1) if s.size else np.zeros((0, 2, 3))
