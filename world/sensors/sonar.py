"""Sonar: ranges along a few body-fixed beams to the seabed and to other bodies.

Computed for the alive agents whose kind carries a sonar (the others read ``max_range``).
Beams are ``[sensors.sonar] beams = [[azimuth, elevation], ...]`` in degrees in the body frame
(azimuth CCW from forward towards the left, elevation up from the body's x–y plane). Each beam
starts on the hull (the body's centre plus ``radius`` along the beam), so a body resting on a
flat seabed reads 0 straight down and a body at depth ``d`` over a flat seabed at ``-h`` reads
``h - d - radius``. Ranges in metres; a beam with no echo within ``max_range`` (or a lost
echo, with probability ``dropout``) reads ``max_range``.

Terrain echoes come from ``shoal.world.terrain.ray_terrain_distance`` (coarse height bounds,
samples every ``step`` metres near the seabed, then bisection); body echoes
from a ray–sphere test against each agent's ``neighbours`` nearest bodies within reach (a k-d
tree query), so the cost stays linear in the number of agents even in a crowd.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree
from shoal.world.sensors.frames import body_to_world, world_to_body
from shoal.world.terrain import ray_terrain_distance


def beam_rays(model: Any, state: Any) -> tuple[np.ndarray, np.ndarray]:
    """World-frame ray origins on the hull and unit directions, both ``(N, B, 3)``."""
    b = state.bodies
    beams = model.sensors.sonar.beams
    n = b.agent_pos.shape[0]
    dirs = body_to_world(np.broadcast_to(beams, (n,) + beams.shape), b.agent_heading,
                         b.agent_pitch)
    origin = b.agent_pos[:, None, :] + dirs * model.bodies.agent_radius[:, None, None]
    return origin, dirs


def body_ranges(model: Any, state: Any, rows: np.ndarray) -> np.ndarray:
    """``(R, B)`` range from the hull of agents ``rows`` along each beam to another sphere.

    ``inf`` where no other body (alive or dead) is hit. Only the ``neighbours`` nearest bodies
    within reach of each agent are candidates (a k-d tree query), which keeps the cost linear
    in N even in a crowd.
    """
    spec = model.sensors.sonar
    b = state.bodies
    pos = b.agent_pos
    radius = model.bodies.agent_radius
    beams = spec.beams
    n, r, nb = pos.shape[0], rows.shape[0], beams.shape[0]
    if n < 2 or r == 0 or spec.neighbours == 0:
        return np.full((r, nb), np.inf)
    reach = spec.max_range + 2.0 * float(radius.max())
    k = min(spec.neighbours + 1, n)
    tree = cKDTree(pos, balanced_tree=False, compact_nodes=False)  # faster to build
    _, idx = tree.query(pos[rows], k=k, distance_upper_bound=reach)
    idx = idx.reshape(r, k)
    valid = (idx < n) & (idx != rows[:, None])
    dst = np.where(valid, idx, 0)
    rel = world_to_body((pos[dst] - pos[rows][:, None, :]).reshape(-1, 3),
                        np.repeat(b.agent_heading[rows], k), np.repeat(b.agent_pitch[rows], k))
    along = rel @ beams.T  # (R * k, B) distance of the closest approach along each beam
    miss2 = np.einsum("pk,pk->p", rel, rel)[:, None] - along * along
    inside = np.square(radius[dst]).reshape(-1, 1) - miss2
    ok = (inside >= 0.0) & (along > 0.0) & valid.reshape(-1, 1)
    t = along - np.sqrt(np.where(ok, inside, 0.0)) - np.repeat(radius[rows], k)[:, None]
    t = np.where(ok, np.maximum(t, 0.0), np.inf).reshape(r, k, nb)
    return t.min(axis=1)


def sonar(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    spec = model.sensors.sonar
    terrain = model.terrain
    origin, dirs = beam_rays(model, state)
    n, nb = origin.shape[:2]
    ranges = np.full((n, nb), np.inf)
    rows = np.flatnonzero(model.sensors.carriers(model, state, "sonar"))
    if rows.size:
        step = spec.step if spec.step > 0 else 0.5 * min(terrain.spacing)
        ranges[rows] = ray_terrain_distance(terrain, origin[rows].reshape(-1, 3),
                                            dirs[rows].reshape(-1, 3), spec.max_range,
                                            step=step).reshape(-1, nb)
    if spec.bodies and rows.size:
        ranges[rows] = np.minimum(ranges[rows], body_ranges(model, state, rows))
    ranges = ranges.ravel()
    echo = ranges <= spec.max_range
    measured = model.sensors.noise["sonar"].apply(np.where(echo, ranges, spec.max_range), rng,
                                                  low=0.0, high=spec.max_range)
    measured[~echo | np.isnan(measured)] = spec.max_range
    return {"sonar": measured.reshape(n, nb)}
