"""The dissolved concentration field's state and its step: sources, advection, diffusion.

A step (every ``motion_dt`` seconds of simulated time, like the droplets) adds each active
source's mass at its position (trilinear shares over the water cells around it), pushes the
field with the current sampled at the cell centres at the start of the step, then diffuses it
(:mod:`shoal.world.dissolved.transport`). Every stage conserves mass to rounding, so
``total_mass + outflow == released`` is an invariant of the run. No random draw is used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from shoal.world.dissolved.config import DissolvedModel, corner_weights
from shoal.world.dissolved.transport import diffuse, remap
from shoal.world.substep import substep

Current = Callable[[np.ndarray, float], np.ndarray]
"""Water velocity ``(K, 3)`` m/s at positions ``(K, 3)`` and time t (``WaterModel.current_at``)."""


@dataclass(frozen=True)
class DissolvedState:
    """``concentration (nx, ny, nz)`` kg/m³; ``released`` and ``outflow`` kg since the start."""

    concentration: np.ndarray
    time: float = 0.0
    lag: float = 0.0
    released: float = 0.0
    outflow: float = 0.0


def initial_dissolved(model: DissolvedModel, current: Current | None = None) -> DissolvedState:
    """The field at tick 0: empty, or after ``model.spin_up`` seconds of the sources.

    A spin-up lets a run start in a developed plume: the sources that start at 0 leak for
    ``spin_up`` seconds before tick 0, with ``current`` (sampled at t = 0 for the whole
    spin-up), in steps of ``motion_dt`` (1 s if that is 0). Their mass counts as released.
    """
    state = DissolvedState(np.zeros(model.shape))
    if model.spin_up <= 0.0:
        return state
    leaking = tuple(replace(s, start=-np.inf) if s.start == 0.0 else s for s in model.sources)
    early = replace(model, sources=leaking)
    step = model.motion_dt if model.motion_dt > 0.0 else 1.0
    steps = max(1, round(model.spin_up / step))
    frozen = None if current is None else (lambda pos, _t: current(pos, 0.0))
    state = replace(state, time=-steps * step)
    for _ in range(steps):
        state = step_dissolved(early, state, step, frozen)
    return replace(state, time=0.0, lag=0.0)


def total_mass(model: DissolvedModel, state: DissolvedState) -> float:
    """Dissolved mass in the grid (kg)."""
    return float(state.concentration.sum()) * model.cell_volume


def concentration_at(model: DissolvedModel, state: DissolvedState, pos: np.ndarray) -> np.ndarray:
    """Concentration (kg/m³) at ``pos (K, 3)``: trilinear over the water cells around each."""
    index, weight = corner_weights(model, np.asarray(pos, dtype=np.float64).reshape(-1, 3))
    return np.sum(state.concentration.ravel()[index] * weight, axis=1)


def step_dissolved(model: DissolvedModel, state: DissolvedState, dt: float,
                   current: Current | None) -> DissolvedState:
    """Advance the field by one world step of ``dt`` s; ``current`` None means still water."""
    clock = substep(state.time, state.lag, dt, model.motion_dt)
    if not clock.due:  # time passes, the field waits
        return replace(state, time=clock.time, lag=clock.lag)
    t0, lag = clock.start, clock.lag
    conc, added = _add_sources(model, state.concentration, t0, lag)
    outflow = 0.0
    if current is not None:
        centres = model.centres.reshape(-1, 3)
        shift = (current(centres, t0) * lag / model.cell).reshape(*model.shape, 3)
        conc, outflow = remap(conc, shift, model.water)
    conc = diffuse(conc, model.water, lag, model.diffusivity, model.cell)
    return DissolvedState(conc, clock.time, 0.0, state.released + added,
                          state.outflow + outflow * model.cell_volume)


def _add_sources(model: DissolvedModel, conc: np.ndarray, t0: float,
                 span: float) -> tuple[np.ndarray, float]:
    """The field with each source's mass over [t0, t0 + span) added; and the mass added (kg)."""
    conc = conc.copy()
    added = 0.0
    for source in model.sources:
        active = min(t0 + span, source.stop) - max(t0, source.start)
        if active <= 0.0 or source.rate == 0.0:
            continue
        mass = source.rate * active
        index, weight = corner_weights(model, source.position[None, :])
        np.add.at(conc.reshape(-1), index[0], weight[0] * mass / model.cell_volume)
        added += mass
    return conc, added
