"""Sonar: ranges along a few body-fixed beams to the seabed and to other bodies.

Beams are ``[sensors.sonar] beams = [[azimuth, elevation], ...]`` in degrees in the body frame
(azimuth CCW from forward towards the left, elevation up from the body's x–y plane). Each beam
starts on the hull (the body's centre plus ``radius`` along the beam), so a body resting on a
flat seabed reads 0 straight down and a body at depth ``d`` over a flat seabed at ``-h`` reads
``h - d - radius``. Ranges in metres; a beam with no echo within ``max_range`` (or a lost
echo, with probability ``dropout``) reads ``max_range``.

Terrain echoes come from :func:`~shoal.world.sensors.raycast.ray_terrain_range` (march +
bisection); body echoes from a ray–sphere test over candidate pairs found by a k-d tree within
``max_range`` plus the radii, so the cost stays linear in the number of agents.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree
from shoal.world.sensors.frames import body_to_world
from shoal.world.sensors.raycast import ray_terrain_range


def beam_rays(model: Any, state: Any) -> tuple[np.ndarray, np.ndarray]:
    """World-frame ray origins on the hull and unit directions, both ``(N, B, 3)``."""
    b = state.bodies
    beams = model.sensors.sonar.beams
    n = b.agent_pos.shape[0]
    dirs = body_to_world(np.broadcast_to(beams, (n,) + beams.shape), b.agent_heading,
                         b.agent_pitch)
    origin = b.agent_pos[:, None, :] + dirs * model.bodies.agent_radius[:, None, None]
    return origin, dirs


def body_ranges(
    pos: np.ndarray, radius: np.ndarray, origin: np.ndarray, dirs: np.ndarray, max_range: float
) -> np.ndarray:
    """``(N, B)`` distance from each beam's hull origin to the first other sphere, or ``inf``."""
    n, nb = origin.shape[:2]
    out = np.full(n * nb, np.inf)
    if n < 2:
        return out.reshape(n, nb)
    reach = max_range + 2.0 * float(radius.max())
    pairs = cKDTree(pos).query_pairs(reach, output_type="ndarray")
    if pairs.shape[0] == 0:
        return out.reshape(n, nb)
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    oc = origin[src] - pos[dst][:, None, :]  # (P, B, 3)
    d = dirs[src]
    half_b = np.einsum("pbk,pbk->pb", oc, d)
    c = np.einsum("pbk,pbk->pb", oc, oc) - np.square(radius[dst])[:, None]
    disc = half_b * half_b - c
    with np.errstate(invalid="ignore"):
        t = -half_b - np.sqrt(disc)
    t = np.where(c <= 0.0, 0.0, t)  # the hull already touches the other sphere
    ok = (c <= 0.0) | ((disc >= 0.0) & (t >= 0.0))
    flat = (src[:, None] * nb + np.arange(nb)[None, :])[ok]
    np.minimum.at(out, flat, t[ok])
    return out.reshape(n, nb)


def sonar(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    spec = model.sensors.sonar
    terrain = model.terrain
    origin, dirs = beam_rays(model, state)
    n, nb = origin.shape[:2]
    step = spec.step if spec.step > 0 else 0.5 * min(terrain.spacing)
    ranges = ray_terrain_range(terrain, origin.reshape(-1, 3), dirs.reshape(-1, 3),
                               spec.max_range, step)
    if spec.bodies:
        ranges = np.minimum(ranges, body_ranges(state.bodies.agent_pos,
                                                model.bodies.agent_radius, origin, dirs,
                                                spec.max_range).ravel())
    echo = ranges <= spec.max_range
    measured = model.sensors.noise["sonar"].apply(np.where(echo, ranges, spec.max_range), rng,
                                                  low=0.0, high=spec.max_range)
    measured[~echo | np.isnan(measured)] = spec.max_range
    return {"sonar": measured.reshape(n, nb)}
