"""The motion of one insoluble droplet in water: buoyancy, gravity and drag relative to the current.

Per unit droplet mass (ρ_o oil density, ρ_w water density, d diameter, μ dynamic viscosity,
C_D the quadratic drag coefficient, s = v − u_water the slip velocity):

    dv/dt = g′ ẑ − (α + β |s|) s,   g′ = g (ρ_w − ρ_o) / ρ_o,
    α = 18 μ / (ρ_o d²)            (Stokes drag 3π μ d s over the droplet's mass),
    β = 3 C_D ρ_w / (4 ρ_o d)      (quadratic drag ½ ρ_w C_D (π d²/4) |s| s over the mass).

The linear term dominates at small Reynolds number Re = ρ_w |s| d / μ (the ratio of the two is
C_D Re / 48), the quadratic one at large Re: one law covers both regimes and reduces exactly to
Stokes' and Newton's laws at the ends. The terminal slip speed solves α u + β u² = |g′|:

    u_t = 2 |g′| / (α + sqrt(α² + 4 β |g′|)),

(Stokes: u_t = g Δρ d² / (18 μ); Newton: u_t = sqrt(4 g Δρ d / (3 C_D ρ_w))), rising when the
oil is lighter than the water and sinking otherwise.

A droplet's response time 1/α is micro- to milliseconds, far shorter than a world step, so the
step uses an exponential integrator with the drag rate linearised at the terminal slip,
k = α + β u_t: over one step, with the water velocity frozen,

    s(dt) = s_t + (s(0) − s_t) e^(−k dt),
    Δx = (u_water + s_t) dt + (s(0) − s_t) (1 − e^(−k dt)) / k,

which is unconditionally stable and whose steady state is exactly the closed-form terminal
velocity. Added mass changes only the transient and is left out.
"""

from __future__ import annotations

import numpy as np


def drag_rates(
    diameter: np.ndarray,
    oil_density: np.ndarray,
    water_density: np.ndarray,
    viscosity: float,
    drag_coefficient: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The linear (α, 1/s) and quadratic (β, 1/m) drag rates per unit droplet mass, ``(P,)``."""
    alpha = 18.0 * viscosity / (oil_density * diameter * diameter)
    beta = 3.0 * drag_coefficient * water_density / (4.0 * oil_density * diameter)
    return alpha, beta


def reduced_gravity(
    oil_density: np.ndarray, water_density: np.ndarray, gravity: float
) -> np.ndarray:
    """Buoyancy minus weight per unit droplet mass, g′ (m/s², positive = upward), ``(P,)``."""
    return gravity * (water_density - oil_density) / oil_density


def terminal_velocity(
    diameter: np.ndarray,
    oil_density: np.ndarray,
    water_density: np.ndarray,
    *,
    gravity: float,
    viscosity: float,
    drag_coefficient: float,
) -> np.ndarray:
    """Closed-form terminal vertical slip velocity (m/s, positive = rising), ``(P,)``."""
    diameter = np.asarray(diameter, dtype=np.float64)
    oil_density = np.asarray(oil_density, dtype=np.float64)
    water_density = np.asarray(water_density, dtype=np.float64)
    alpha, beta = drag_rates(diameter, oil_density, water_density, viscosity, drag_coefficient)
    return terminal_from_rates(alpha, beta, reduced_gravity(oil_density, water_density, gravity))


def terminal_from_rates(alpha: np.ndarray, beta: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Terminal slip velocity solving α u + β u² = |g′|, signed like g′, ``(P,)``."""
    speed = 2.0 * np.abs(g) / (alpha + np.sqrt(alpha * alpha + 4.0 * beta * np.abs(g)))
    return np.copysign(speed, g)


def advance(
    vel: np.ndarray,
    water_vel: np.ndarray,
    terminal: np.ndarray,
    rate: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """One exponential-integrator step: new velocities and displacements, both ``(P, 3)``.

    ``vel`` and ``water_vel`` are ``(P, 3)``, ``terminal`` the vertical terminal slip ``(P,)``,
    ``rate`` the linearised drag rate k ``(P,)`` (1/s).
    """
    slip_t = np.zeros_like(vel)
    slip_t[:, 2] = terminal
    excess = vel - water_vel - slip_t
    decay = np.exp(-rate * dt)[:, None]
    new_vel = water_vel + slip_t + excess * decay
    # (1 - e^-k dt) / k; k >= 18 μ / (ρ_o d²) > 0 always
    lag = (-np.expm1(-rate * dt) / rate)[:, None]
    displacement = (water_vel + slip_t) * dt + excess * lag
    return new_vel, displacement
