"""The motion of one insoluble droplet in water: buoyancy, gravity and drag relative to the current.

Per unit droplet mass (ρ_o oil density, ρ_w water density, d diameter, μ dynamic viscosity,
s = v − u_water the slip velocity, Re = ρ_w |s| d / μ the droplet's Reynolds number):

    dv/dt = g′ ẑ − (3 ρ_w C_D(Re) / (4 ρ_o d)) |s| s,   g′ = g (ρ_w − ρ_o) / ρ_o,

with the rigid-sphere drag curve of Schiller & Naumann (1933), the standard correlation up to
Re ≈ 800–1000 (Clift, Grace & Weber 1978, table 5.2), joined to Newton's regime:

    C_D(Re) = max(24/Re (1 + 0.15 Re^0.687), C_N),   C_N = ``drag_coefficient`` (0.44).

The two branches cross near Re ≈ 1000 for C_N = 0.44, so the law is continuous, reduces to
Stokes' law (C_D = 24/Re) as Re → 0 and stays at the Newton plateau beyond. A sum of a Stokes
and a constant-C_D term (the earlier law here) under-predicts C_D by ~40 % at Re ≈ 5–10, where
most oil droplets of 0.3–1 mm rise, and so over-predicts their rise speed by a third.

The terminal slip solves the force balance C_D(Re) Re² = 4/3 Ar, Ar = g |Δρ| ρ_w d³ / μ²
(the Archimedes number); the left side rises monotonically with Re, so Newton's method in
log Re converges from the Stokes estimate in a few steps.

A droplet's response time is micro- to milliseconds, far shorter than a world step, so the step
uses an exponential integrator with the drag rate linearised at the terminal slip (the secant
rate k = |g′| / u_t = 18 μ/(ρ_o d²) · C_D Re / 24): over one step, with the water velocity frozen,

    s(dt) = s_t + (s(0) − s_t) e^(−k dt),
    Δx = (u_water + s_t) dt + (s(0) − s_t) (1 − e^(−k dt)) / k,

which is unconditionally stable and whose steady state is exactly the terminal velocity. Added
mass changes only the transient and is left out; so are the internal circulation of very clean
small drops (Hadamard–Rybczynski) and the flattening of drops above a few millimetres, which
both move real droplets off the rigid-sphere curve.
"""

from __future__ import annotations

import numpy as np

NEWTON_DRAG_COEFFICIENT = 0.44
"""C_D of a sphere on the Newton plateau (Re ≈ 10³–10⁵), the default of ``drag_coefficient``."""

_NEWTON_STEPS = 40


def drag_coefficient(reynolds: np.ndarray, newton_coefficient: float) -> np.ndarray:
    """C_D of a rigid sphere at Reynolds number ``reynolds`` (> 0), ``(P,)``."""
    re = np.asarray(reynolds, dtype=np.float64)
    return np.maximum(24.0 / re * (1.0 + 0.15 * re**0.687), newton_coefficient)


def _drag_ratio(re: np.ndarray, newton_coefficient: float) -> np.ndarray:
    """C_D Re / 24: the drag over Stokes' drag at the same slip, 1 as Re → 0, ``(P,)``."""
    return np.maximum(1.0 + 0.15 * re**0.687, newton_coefficient * re / 24.0)


def terminal_reynolds(archimedes: np.ndarray, newton_coefficient: float) -> np.ndarray:
    """Re at terminal speed: the root of C_D(Re) Re² = 4/3 Ar, ``(P,)`` (0 where Ar is 0)."""
    target = (4.0 / 3.0) * np.asarray(archimedes, dtype=np.float64)
    positive = target > 0.0
    log_target = np.log(np.where(positive, target, 1.0))
    x = np.log(np.where(positive, target, 1.0) / 24.0)  # Stokes: 24 Re = 4/3 Ar
    for _ in range(_NEWTON_STEPS):
        re = np.exp(x)
        ratio = _drag_ratio(re, newton_coefficient)
        # ln(C_D Re²) = ln(24 Re · ratio); d/d(ln Re) = 1 + d ln(ratio) / d ln Re, in [1, 2]
        sn = 1.0 + 0.15 * re**0.687
        slope = np.where(sn >= newton_coefficient * re / 24.0,
                         1.0 + 0.15 * 0.687 * re**0.687 / sn, 2.0)
        step = (np.log(24.0 * re * ratio) - log_target) / slope
        x = x - step
        if np.all(np.abs(step[positive]) < 1e-13):
            break
    return np.where(positive, np.exp(x), 0.0)


def reduced_gravity(
    oil_density: np.ndarray, water_density: np.ndarray, gravity: float
) -> np.ndarray:
    """Buoyancy minus weight per unit droplet mass, g′ (m/s², positive = upward), ``(P,)``."""
    return gravity * (water_density - oil_density) / oil_density


def terminal_slip(
    diameter: np.ndarray,
    oil_density: np.ndarray,
    water_density: np.ndarray,
    *,
    gravity: float,
    viscosity: float,
    drag_coefficient: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Terminal vertical slip (m/s, signed like g′) and the linearised drag rate k (1/s).

    Both ``(P,)``.
    """
    diameter = np.asarray(diameter, dtype=np.float64)
    oil_density = np.asarray(oil_density, dtype=np.float64)
    water_density = np.asarray(water_density, dtype=np.float64)
    g = reduced_gravity(oil_density, water_density, gravity)
    archimedes = (np.abs(g) * oil_density * water_density * diameter**3 / viscosity**2)
    re = terminal_reynolds(archimedes, drag_coefficient)
    speed = re * viscosity / (water_density * diameter)
    stokes_rate = 18.0 * viscosity / (oil_density * diameter * diameter)
    return np.copysign(speed, g), stokes_rate * _drag_ratio(re, drag_coefficient)


def terminal_velocity(
    diameter: np.ndarray,
    oil_density: np.ndarray,
    water_density: np.ndarray,
    *,
    gravity: float,
    viscosity: float,
    drag_coefficient: float = NEWTON_DRAG_COEFFICIENT,
) -> np.ndarray:
    """Terminal vertical slip velocity (m/s, positive = rising), ``(P,)``."""
    return terminal_slip(diameter, oil_density, water_density, gravity=gravity,
                         viscosity=viscosity, drag_coefficient=drag_coefficient)[0]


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
