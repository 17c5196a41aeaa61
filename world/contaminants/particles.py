"""Insoluble contaminants: oil droplets released from sources, rising to join the surface slick.

A :class:`ContaminantModel` lists droplet sources (position, release rate in droplets per
second, median diameter and log-normal spread, oil density, active time window) and the
shared parameters: the fixed particle capacity, turbulent diffusivities (m²/s, horizontal and
vertical) and the quadratic drag coefficient. A :class:`ParticleState` holds fixed-capacity
arrays over P particle slots; inactive slots are reused by new releases.

``step_particles(model, state, rng)`` per step, in this order:

1. **release**: per source, ``rate · dt`` droplets on average — a Poisson draw
   (``release = "poisson"``) or a deterministic accumulator that carries the fraction over
   (``"steady"``); new droplets start at the source (uniform in a sphere of ``radius``) moving
   with the water. When every slot is taken a new droplet is counted in ``dropped``.
2. **motion**: buoyancy, gravity and drag relative to the current (see :mod:`.droplets`;
   water density from the water column at each droplet's depth), then a turbulent random walk
   ``sqrt(2 K dt) · N(0, 1)`` per axis.
3. **seabed**: a droplet stays at least its radius above ``model.terrain.height_at``.
4. **surface**: droplets reaching z >= 0 are deactivated and returned as
   :class:`SurfacedOil` (positions and volumes) for the slick; droplets leaving the terrain's
   horizontal extent are deactivated and counted in ``lost``.

Steps 1–4 run once ``motion_dt`` seconds (default 0.05 s, or every step if smaller than
``dt``) have passed since they last ran, over that whole interval: the integrator is exact for
any interval with the current frozen, the random walk is exact in distribution, and droplets
move millimetres per 10 ms cycle, so the world need not pay for them every cycle. Between runs
the state (and its k-d tree) is shared.

``droplet_concentration_at`` gives droplets per cubic metre within a sphere around each query
point (``oil_volume_fraction_at`` the oil volume per unit volume), via a k-d tree over the
active droplets that is built once per state and reused by every query on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from shoal.world.contaminants import droplets
from shoal.world.contaminants.model import ContaminantModel, DropletSource
from shoal.world.slots import ActiveSlots
from shoal.world.substep import substep


@dataclass(frozen=True)
class SurfacedOil:
    """Droplets that reached the surface this step: ``xy (S, 2)`` m and ``volume (S,)`` m³."""

    xy: np.ndarray
    volume: np.ndarray

    @classmethod
    def empty(cls) -> SurfacedOil:
        return cls(np.zeros((0, 2)), np.zeros(0))

    def __len__(self) -> int:
        return int(self.volume.shape[0])


@dataclass(frozen=True)
class ParticleState(ActiveSlots):
    """Droplets in fixed-capacity slots (P = capacity); inactive slots hold stale values.

    ``particle_pos (P, 3)`` m, ``particle_vel (P, 3)`` m/s, ``particle_active (P,)`` bool,
    ``particle_radius (P,)`` m, ``particle_age (P,)`` s, ``particle_source (P,)`` source
    index; ``release_accumulator (S,)`` droplets owed per source (steady release); ``time`` s,
    ``lag`` s since the droplets last moved;
    running totals ``released`` (with their ``released_volume`` m³), ``dropped`` (no free
    slot), ``surfaced`` (with their ``surfaced_volume`` m³) and ``lost`` (left the terrain).
    """

    particle_pos: np.ndarray
    particle_vel: np.ndarray
    particle_active: np.ndarray
    particle_radius: np.ndarray
    particle_age: np.ndarray
    particle_source: np.ndarray
    release_accumulator: np.ndarray
    time: float = 0.0
    lag: float = 0.0
    released: int = 0
    released_volume: float = 0.0
    dropped: int = 0
    surfaced: int = 0
    surfaced_volume: float = 0.0
    lost: int = 0
    POSITIONS = "particle_pos"
    ACTIVE = "particle_active"
    BALANCED = False

    @property
    def particle_volume(self) -> np.ndarray:
        """``(P,)`` droplet volumes (m³), 4/3 π r³."""
        return (4.0 / 3.0) * math.pi * self.particle_radius**3


__all__ = [
    "ContaminantModel", "DropletSource", "ParticleState", "SurfacedOil", "initial_particles",
    "step_particles", "droplet_concentration_at", "oil_volume_fraction_at",
]


def initial_particles(cm: ContaminantModel) -> ParticleState:
    """Empty slots for ``cm.capacity`` droplets (zero slots when disabled)."""
    p = cm.capacity if cm.active else 0
    return ParticleState(
        particle_pos=np.zeros((p, 3)),
        particle_vel=np.zeros((p, 3)),
        particle_active=np.zeros(p, dtype=bool),
        particle_radius=np.zeros(p),
        particle_age=np.zeros(p),
        particle_source=np.zeros(p, dtype=np.int32),
        release_accumulator=np.zeros(len(cm.sources)),
    )


def _feature(model: Any, name: str) -> bool:
    features = getattr(model, "features", None)
    return True if features is None else bool(getattr(features, name, True))


def _release(
    model: Any, state: ParticleState, t: float, h: float, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], np.ndarray, int, int, float]:
    """Droplets released during [t, t + h) written into free slots of copies of the arrays.

    Returns the arrays, the release accumulator, how many were placed, how many dropped and
    the placed volume (m³).
    """
    cm: ContaminantModel = model.contaminants
    acc = state.release_accumulator.copy()
    counts = np.zeros(len(cm.sources), dtype=np.int64)
    for i, src in enumerate(cm.sources):
        overlap = min(t + h, src.stop) - max(t, src.start)
        if overlap <= 1e-12 * max(h, 1.0) or src.rate <= 0.0:
            continue
        if cm.release == "poisson":
            counts[i] = rng.poisson(src.rate * overlap)
        else:
            acc[i] += src.rate * overlap
            counts[i] = int(math.floor(acc[i] + 1e-9))
            acc[i] -= counts[i]
    arrays = {
        "particle_pos": state.particle_pos.copy(),
        "particle_vel": state.particle_vel.copy(),
        "particle_active": state.particle_active.copy(),
        "particle_radius": state.particle_radius.copy(),
        "particle_age": state.particle_age.copy(),
        "particle_source": state.particle_source.copy(),
    }
    wanted = int(counts.sum())
    if wanted == 0:
        return arrays, acc, 0, 0, 0.0
    free = np.flatnonzero(~arrays["particle_active"])
    placed = min(wanted, free.size)
    source = np.repeat(np.arange(len(cm.sources)), counts)[:placed]
    slots = free[:placed]
    centre = np.array([s.position for s in cm.sources])[source]
    reach = np.array([s.radius for s in cm.sources])[source]
    direction = rng.standard_normal((placed, 3))
    direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-300)
    pos = centre + direction * (reach * np.cbrt(rng.random(placed)))[:, None]
    median = np.array([s.diameter for s in cm.sources])[source]
    spread = np.array([s.diameter_spread for s in cm.sources])[source]
    diameter = median * np.exp(spread * rng.standard_normal(placed))
    arrays["particle_pos"][slots] = pos
    arrays["particle_vel"][slots] = _water_velocity(model, pos, t)  # no slip at release
    arrays["particle_active"][slots] = True
    arrays["particle_radius"][slots] = 0.5 * diameter
    arrays["particle_age"][slots] = 0.0
    arrays["particle_source"][slots] = source
    volume = float(np.sum(math.pi / 6.0 * diameter**3))
    return arrays, acc, placed, wanted - placed, volume


def _water_velocity(model: Any, pos: np.ndarray, t: float) -> np.ndarray:
    """The current at ``pos (K, 3)``, or zeros when currents are switched off or still."""
    water = model.water
    if not _feature(model, "currents") or water.current.is_still:
        return np.zeros_like(pos)
    return water.current_at(pos, t)


def step_particles(
    model: Any, state: ParticleState, rng: np.random.Generator
) -> tuple[ParticleState, SurfacedOil]:
    """Release, move and surface droplets for one step of ``model.dt`` seconds.

    ``model`` is the world :class:`~shoal.world.model.Model` (``dt``, ``gravity``, ``water``,
    ``terrain``, ``contaminants``, optional ``features``). Returns the new state and the oil
    that surfaced this step. A disabled model returns the state unchanged at no cost.
    """
    cm: ContaminantModel = model.contaminants
    if not cm.active or not _feature(model, "contaminants") or state.particle_pos.shape[0] == 0:
        return state, SurfacedOil.empty()
    clock = substep(state.time, state.lag, float(model.dt), cm.motion_dt)
    if not clock.due:  # time passes, the droplets wait
        waiting = replace(state, time=clock.time, lag=clock.lag)
        object.__setattr__(waiting, "_index", state._index)  # same droplets, same tree
        return waiting, SurfacedOil.empty()
    t0, dt = clock.start, clock.lag
    arrays, acc, placed, dropped, placed_volume = _release(model, state, t0, dt, rng)
    surfaced, lost = _move(model, arrays, t0, dt, rng)
    return replace(
        state,
        **arrays,
        release_accumulator=acc,
        time=clock.time,
        lag=0.0,
        released=state.released + placed,
        released_volume=state.released_volume + placed_volume,
        dropped=state.dropped + dropped,
        surfaced=state.surfaced + len(surfaced),
        surfaced_volume=state.surfaced_volume + float(surfaced.volume.sum()),
        lost=state.lost + lost,
    ), surfaced


def _move(model: Any, arrays: dict[str, np.ndarray], t0: float, dt: float,
          rng: np.random.Generator) -> tuple[SurfacedOil, int]:
    """Steps 2-4 over ``dt`` from ``t0``, in place on ``arrays``: what surfaced, how many left."""
    cm: ContaminantModel = model.contaminants
    water = model.water
    active = arrays["particle_active"]
    slots = np.flatnonzero(active)
    surfaced = SurfacedOil.empty()
    lost = 0
    if slots.size:
        pos = arrays["particle_pos"][slots]
        vel = arrays["particle_vel"][slots]
        radius = arrays["particle_radius"][slots]
        oil_density = cm.source_oil_density[arrays["particle_source"][slots]]
        water_density = water.density_at(pos[:, 2])
        diameter = 2.0 * radius
        terminal, rate = droplets.terminal_slip(
            diameter, oil_density, water_density, gravity=float(model.gravity),
            viscosity=water.viscosity, drag_coefficient=cm.drag_coefficient)
        water_vel = _water_velocity(model, pos, t0)
        vel, move = droplets.advance(vel, water_vel, terminal, rate, dt)
        pos = pos + move
        if cm.diffusivity > 0.0 or cm.vertical_diffusivity > 0.0:
            sigma = np.sqrt(2.0 * dt * np.array(
                [cm.diffusivity, cm.diffusivity, cm.vertical_diffusivity]))
            pos = pos + rng.standard_normal(pos.shape) * sigma
        pos, vel, outside = _bound_by_terrain(model, pos, vel, radius)
        up = pos[:, 2] >= 0.0
        if np.any(up):
            volume = (4.0 / 3.0) * math.pi * radius[up] ** 3
            surfaced = SurfacedOil(pos[up, :2].copy(), volume)
        gone = up | outside
        lost = int(np.count_nonzero(outside & ~up))
        arrays["particle_pos"][slots] = pos
        arrays["particle_vel"][slots] = vel
        arrays["particle_age"][slots] += dt
        active[slots[gone]] = False
    return surfaced, lost


def _bound_by_terrain(
    model: Any, pos: np.ndarray, vel: np.ndarray, radius: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep droplets above the seabed; flag those outside the terrain's horizontal extent."""
    terrain = getattr(model, "terrain", None)
    outside = np.zeros(pos.shape[0], dtype=bool)
    if terrain is None:
        return pos, vel, outside
    floor = terrain.height_at(pos[:, :2]) + radius
    below = pos[:, 2] < floor
    if np.any(below):
        pos[below, 2] = floor[below]
        vel[below, 2] = np.maximum(vel[below, 2], 0.0)
    x0, y0 = float(terrain.origin[0]), float(terrain.origin[1])
    outside = (
        (pos[:, 0] < x0) | (pos[:, 0] > x0 + terrain.size_x)
        | (pos[:, 1] < y0) | (pos[:, 1] > y0 + terrain.size_y)
    )
    return pos, vel, outside


def _near_droplets(particles: ParticleState, pos: Any, radius: float) -> tuple[np.ndarray, Any]:
    """Query points ``(K, 3)`` and the indices of those within ``radius`` of the droplets' box."""
    pos = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
    tree, _ = particles.tree()
    if tree is None or radius <= 0.0:
        return pos, None
    near = np.all((pos >= tree.mins - radius) & (pos <= tree.maxes + radius), axis=1)
    return pos, np.flatnonzero(near)


def droplet_concentration_at(
    model: Any, particles: ParticleState, pos: Any, radius: float
) -> np.ndarray:
    """Droplets per m³ within ``radius`` m of each point ``pos (K, 3)``, as ``(K,)``."""
    del model  # the state holds everything; kept for the sensors' uniform signature
    pos, near = _near_droplets(particles, pos, radius)
    out = np.zeros(pos.shape[0])
    if near is None or near.size == 0:
        return out
    tree, _ = particles.tree()
    out[near] = _count_within(tree, pos[near], radius) / ((4.0 / 3.0) * math.pi * radius**3)
    return out


def _count_within(tree: cKDTree, pos: np.ndarray, radius: float, k: int = 8) -> np.ndarray:
    """Droplets within ``radius`` of each point ``(K,)``.

    A k-nearest query (cheaper per point than scipy's ball query), falling back to the ball
    query where all k neighbours lie within the radius.
    """
    dist, _ = tree.query(pos, k=k, distance_upper_bound=radius * (1.0 + 1e-9))
    counts = np.count_nonzero(dist <= radius, axis=1)
    full = np.flatnonzero(counts == k)
    if full.size:
        counts[full] = tree.query_ball_point(pos[full], r=radius, return_length=True)
    return counts.astype(np.float64)


def oil_volume_fraction_at(
    model: Any, particles: ParticleState, pos: Any, radius: float
) -> np.ndarray:
    """Oil volume per unit water volume within ``radius`` m of each ``pos (K, 3)``, ``(K,)``."""
    del model
    pos, near = _near_droplets(particles, pos, radius)
    out = np.zeros(pos.shape[0])
    if near is None or near.size == 0:
        return out
    tree, slots = particles.tree()
    pairs = cKDTree(pos[near]).sparse_distance_matrix(tree, radius, output_type="ndarray")
    volume = particles.particle_volume[slots][pairs["j"]]
    total = np.bincount(pairs["i"], weights=volume, minlength=near.size)
    out[near] = total / ((4.0 / 3.0) * math.pi * radius**3)
    return out
