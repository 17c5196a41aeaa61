"""The surface oil slick as a weight–spring mesh of oil patches (nodes) joined by springs.

Each node i is a patch of oil: position x_i (M, 2), velocity v_i, volume V_i, radius R_i, mass
ρ_o V_i. Its thickness profile is a lens, ``h(r) = 2 V / (π R²) · (1 − r² / R²)`` for r < R
(which integrates to V, with mean thickness V / (π R²) and second moment R² / 3).

Per step of dt (the force–momentum–position cycle, see :func:`step_slick`):

1. **join**: oil that surfaced this step (:class:`~shoal.world.contaminants.SurfacedOil`)
   adds its volume to the nearest node when it lands within that node's radius plus
   ``merge_distance``; otherwise it becomes a new node (radius: the droplet's), linked by
   springs to up to ``max_links`` nearest nodes within ``link_radius``. A full mesh merges
   into the nearest node, so oil is never lost.
2. **spreading** (Fay's gravity–viscous regime): a patch of volume V on water of kinematic
   viscosity ν spreads as ``R(t) = k (Δ g V² t^(3/2) / ν^(1/2))^(1/6)``, Δ = (ρ_w − ρ_o) / ρ_w,
   k = ``spreading_coefficient`` (1.45, Fay 1971). In rate form this is exactly
   ``d(R⁴)/dt = k⁴ (Δ g V² / √ν)^(2/3)``, integrated per node while its mean thickness is above
   ``terminal_thickness`` (where real slicks stop spreading and break up).
3. **springs**: spring (i, j) has rest length ``max(L₀, R_i + R_j)`` (L₀ its length when made):
   the rest length grows as the patches spread, so neighbours push apart and the mesh spreads;
   a stretched spring pulls its ends together (the film's cohesion against shear). Force
   ``μ_ij (κ (L − rest) + c (Δv · n)) n`` with μ_ij the pair's reduced mass, κ =
   ``spring_stiffness`` (1/s², stiffness per unit reduced mass), c = ``damping`` (1/s); a spring
   stretched past ``break_stretch`` × rest breaks. Pairwise forces conserve momentum.
4. **drift**: drag towards the surface water velocity plus ``wind_factor`` × wind (the 3 %
   rule), ``dv/dt = −γ (v − u_surface − α W)`` with γ = ``drag`` (1/s), integrated exactly.
   Then x += v dt. Springs are sub-stepped when κ dt² or c dt would make the step unstable.
5. **evaporation** (off by default): ``V ← V e^(−λ dt)``, λ = ``evaporation_rate`` (1/s).

Oil joins the mesh every step; steps 2–5 run once ``mesh_dt`` seconds (default 0.1 s, or
every step if smaller than ``dt``) have passed since they last ran, over that whole interval:
the slick moves centimetres per second, so a 10 ms world cycle need not pay for it each time.

``slick_thickness_at(model, state, xy (K, 2)) -> (K,)`` metres sums the nodes' lenses.
The slick draws no random numbers; ``rng`` is accepted for the uniform step signature.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from shoal.world import tables as cfg
from shoal.world.slick.mesh import SlickState, initial_slick, join_oil, node_thickness
from shoal.world.substep import substep

__all__ = [
    "SlickModel", "SlickState", "initial_slick", "step_slick", "slick_thickness_at",
    "slick_volume", "slick_centroid", "slick_spread",
]

SLICK_KEYS = (
    "enabled", "capacity", "max_links", "link_radius", "merge_distance", "spring_stiffness",
    "damping", "break_stretch", "drag", "wind_factor", "spreading_coefficient",
    "terminal_thickness", "oil_density", "evaporation_rate", "mesh_dt",
)


@dataclass(frozen=True)
class SlickModel:
    """Parameters of the surface slick mesh; the default ``SlickModel()`` is disabled (no-op)."""

    enabled: bool = False
    capacity: int = 0
    max_links: int = 6
    link_radius: float = 5.0
    merge_distance: float = 0.5
    spring_stiffness: float = 0.5
    damping: float = 0.5
    break_stretch: float = 4.0
    drag: float = 1.0
    wind_factor: float = 0.03
    spreading_coefficient: float = 1.45
    terminal_thickness: float = 1e-6
    oil_density: float = 850.0
    evaporation_rate: float = 0.0
    mesh_dt: float = 0.1

    @property
    def active(self) -> bool:
        return self.enabled and self.capacity > 0

    @classmethod
    def from_config(cls, table: Mapping[str, Any] | None, *, where: str) -> SlickModel:
        """Parse ``[slick]`` (absent or ``enabled = false``: disabled)."""
        if table is None:
            return cls()
        cfg.check_keys(table, SLICK_KEYS, where=where)

        def num(key: str, default: float, **bounds: Any) -> float:
            return cfg.number(table, key, default, where=where, **bounds)

        return cls(
            enabled=cfg.flag(table, "enabled", True, where=where),
            capacity=cfg.integer(table, "capacity", 2000, where=where, minimum=0),
            max_links=cfg.integer(table, "max_links", 6, where=where, minimum=0),
            link_radius=num("link_radius", 5.0, minimum=0.0),
            merge_distance=num("merge_distance", 0.5, minimum=0.0),
            spring_stiffness=num("spring_stiffness", 0.5, minimum=0.0),
            damping=num("damping", 0.5, minimum=0.0),
            break_stretch=num("break_stretch", 4.0, minimum=0.0),
            drag=num("drag", 1.0, minimum=0.0),
            wind_factor=num("wind_factor", 0.03, minimum=0.0, maximum=1.0),
            spreading_coefficient=num("spreading_coefficient", 1.45, minimum=0.0),
            terminal_thickness=num("terminal_thickness", 1e-6, positive=True),
            oil_density=num("oil_density", 850.0, positive=True),
            evaporation_rate=num("evaporation_rate", 0.0, minimum=0.0),
            mesh_dt=num("mesh_dt", 0.1, minimum=0.0),
        )


def _feature(model: Any, name: str) -> bool:
    features = getattr(model, "features", None)
    return True if features is None else bool(getattr(features, name, True))


def drift_velocity(model: Any, xy: np.ndarray, t: float) -> np.ndarray:
    """Where the oil is carried: surface current plus ``wind_factor`` × wind, ``(K, 2)``."""
    water, sm = model.water, model.slick
    out = np.broadcast_to(sm.wind_factor * np.asarray(water.wind, dtype=np.float64),
                          xy.shape).copy()
    if _feature(model, "currents") and not water.current.is_still:
        out += water.surface_current_at(xy, t)
    return out


def fay_rate(
    sm: SlickModel, volume: np.ndarray, *, water_density: float, viscosity: float, gravity: float
) -> np.ndarray:
    """d(R⁴)/dt (m⁴/s) of Fay's gravity–viscous spreading for patches of ``volume (M,)``."""
    delta = max((water_density - sm.oil_density) / water_density, 0.0)
    nu = viscosity / water_density
    spread = delta * gravity * volume**2 / math.sqrt(nu)
    return sm.spreading_coefficient**4 * spread ** (2.0 / 3.0)


def step_slick(
    model: Any, state: SlickState, surfaced: Any, rng: np.random.Generator | None = None
) -> SlickState:
    """Join surfaced oil, spread, pull springs, drift and evaporate for one step of ``model.dt``.

    ``model`` is the world :class:`~shoal.world.model.Model` (``dt``, ``gravity``, ``water``,
    ``slick``, optional ``features``); ``surfaced`` the ``SurfacedOil`` from
    ``step_particles`` (or None). A disabled model returns the state unchanged.
    """
    del rng  # the slick is deterministic
    sm: SlickModel = model.slick
    if not sm.active or not _feature(model, "slick") or state.node_pos.shape[0] == 0:
        return state
    clock = substep(state.time, state.lag, float(model.dt), sm.mesh_dt)
    has_oil = surfaced is not None and len(surfaced) > 0
    if not has_oil and (not clock.due or not state.node_active.any()):
        return replace(state, time=clock.time, lag=clock.next_lag)
    arrays = state.arrays_copy()
    joined = 0.0
    if has_oil:
        joined = join_oil(sm, arrays, surfaced.xy, surfaced.volume,
                          lambda xy: drift_velocity(model, xy, state.time))
    evaporated = 0.0
    idx = np.flatnonzero(arrays["node_active"])
    if clock.due and idx.size:
        _spread(model, arrays, idx, clock.lag)
        _move(model, arrays, idx, clock.lag, clock.start)
        evaporated = _evaporate(sm, arrays, idx, clock.lag)
    return replace(
        state, **arrays, time=clock.time, lag=clock.next_lag,
        joined_volume=state.joined_volume + joined,
        evaporated_volume=state.evaporated_volume + evaporated,
    )


def _evaporate(sm: SlickModel, arrays: dict[str, np.ndarray], idx: np.ndarray,
               dt: float) -> float:
    """First-order evaporation ``V e^(−λ dt)``; returns the volume lost (m³)."""
    if sm.evaporation_rate <= 0.0:
        return 0.0
    before = arrays["node_volume"][idx]
    after = before * math.exp(-sm.evaporation_rate * dt)
    arrays["node_volume"][idx] = after
    lost = float(np.sum(before - after))
    gone = idx[after < 1e-18]
    if gone.size:  # a patch too thin to matter: drop it and its springs
        lost += float(np.sum(arrays["node_volume"][gone]))
        arrays["node_active"][gone] = False
        arrays["node_volume"][gone] = 0.0
        dead = np.isin(arrays["spring_nodes"], gone).any(axis=1)
        arrays["spring_active"][dead] = False
    return lost


def _spread(model: Any, arrays: dict[str, np.ndarray], idx: np.ndarray, dt: float) -> None:
    """Grow each patch's radius by Fay's law while it is thicker than the terminal thickness."""
    sm: SlickModel = model.slick
    if sm.spreading_coefficient <= 0.0:
        return
    volume = arrays["node_volume"][idx]
    radius = arrays["node_radius"][idx]
    rho = float(model.water.density_at(np.zeros(1))[0])
    rate = fay_rate(sm, volume, water_density=rho, viscosity=model.water.viscosity,
                    gravity=float(model.gravity))
    grown = (radius**4 + rate * dt) ** 0.25
    widest = np.sqrt(volume / (math.pi * sm.terminal_thickness))
    arrays["node_radius"][idx] = np.maximum(radius, np.minimum(grown, widest))


def _move(model: Any, arrays: dict[str, np.ndarray], idx: np.ndarray, dt: float, t: float) -> None:
    """Springs and drift by semi-implicit (symplectic) Euler, sub-stepped for stability."""
    sm: SlickModel = model.slick
    pos, vel = arrays["node_pos"], arrays["node_vel"]
    springs = np.flatnonzero(arrays["spring_active"])
    n_sub = 1
    if springs.size:
        n_sub = max(1, math.ceil(dt * math.sqrt(sm.spring_stiffness) / 0.2),
                    math.ceil(dt * sm.damping / 0.5))
    h = dt / n_sub
    decay = math.exp(-sm.drag * h)
    for _ in range(n_sub):
        if springs.size:
            springs = _spring_kick(sm, arrays, springs, h)
        target = drift_velocity(model, pos[idx], t)
        vel[idx] = target + (vel[idx] - target) * decay
        pos[idx] += vel[idx] * h


def _spring_kick(sm: SlickModel, arrays: dict[str, np.ndarray], springs: np.ndarray,
                 h: float) -> np.ndarray:
    """Apply one sub-step of spring impulses; returns the springs that did not break."""
    pos, vel, mass = arrays["node_pos"], arrays["node_vel"], arrays["node_volume"]
    i, j = arrays["spring_nodes"][springs, 0], arrays["spring_nodes"][springs, 1]
    d = pos[j] - pos[i]
    length = np.hypot(d[:, 0], d[:, 1])
    n = d / np.maximum(length, 1e-12)[:, None]
    rest = np.maximum(arrays["spring_length0"][springs],
                      arrays["node_radius"][i] + arrays["node_radius"][j])
    if sm.break_stretch > 0.0:
        broken = length > sm.break_stretch * np.maximum(rest, 1e-12)
        if np.any(broken):
            arrays["spring_active"][springs[broken]] = False
            keep = ~broken
            springs, i, j, n, length, rest = (a[keep] for a in (springs, i, j, n, length, rest))
    closing = np.einsum("ij,ij->i", vel[j] - vel[i], n)
    reduced = mass[i] * mass[j] / np.maximum(mass[i] + mass[j], 1e-300)
    force = reduced * (sm.spring_stiffness * (length - rest) + sm.damping * closing)
    f = force[:, None] * n
    total = np.zeros_like(pos)
    for axis in (0, 1):
        total[:, axis] = (np.bincount(i, weights=f[:, axis], minlength=pos.shape[0])
                          - np.bincount(j, weights=f[:, axis], minlength=pos.shape[0]))
    ends = arrays["node_active"]
    vel[ends] += h * total[ends] / mass[ends, None]
    return springs


def slick_thickness_at(model: Any, state: SlickState, xy: Any) -> np.ndarray:
    """Oil thickness (m) at points ``xy (K, 2)``: the sum of the nodes' lens profiles, ``(K,)``.

    ``model`` is unused (the state carries the mesh); the world Model or the SlickModel both do.
    """
    del model
    return node_thickness(state, np.asarray(xy, dtype=np.float64).reshape(-1, 2))


def slick_volume(state: SlickState) -> float:
    """Total oil volume (m³) on the surface."""
    return float(np.sum(state.node_volume[state.node_active]))


def slick_centroid(state: SlickState) -> np.ndarray:
    """Volume-weighted centre of the slick ``(2,)`` (NaN when empty)."""
    v = state.node_volume[state.node_active]
    if v.sum() <= 0.0:
        return np.full(2, np.nan)
    return (state.node_pos[state.node_active] * v[:, None]).sum(axis=0) / v.sum()


def slick_spread(state: SlickState) -> float:
    """Second moment of the thickness field about its centroid (m²): Σ V (|x − x̄|² + R²/3) / ΣV."""
    active = state.node_active
    v = state.node_volume[active]
    if v.sum() <= 0.0:
        return 0.0
    d = state.node_pos[active] - slick_centroid(state)
    r = state.node_radius[active]
    return float(np.sum(v * (np.sum(d * d, axis=1) + r * r / 3.0)) / v.sum())
