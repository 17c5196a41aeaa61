"""The pure world step: ``step(model, state, actions, rng) -> State``.

Phases, always in this order (as in ARGoS: act, then physics, then the rest of the world):

1. **act** — only validated :class:`~shoal.world.actions.Actions` reach here. An agent can act
   when its process is alive, its battery is not empty and it sent an action this tick. The
   emitter switch is updated (emitters only); docking transfers battery energy from vehicles to
   the anchored nodes they dock with (``features.docking``).
2. **dynamics** — water density and current at each body, fins, gravity and buoyancy, thrust,
   drag relative to the current (``features.currents``), the speed cap
   (:mod:`shoal.world.physics.dynamics`). Bodies that cannot act get no thrust and no fins:
   dead or exhausted agents drift. Nodes held in place keep zero velocity; moored nodes lose
   the outward velocity of a taut line.
3. **collision** — the sweep from ``x_n`` with ``v_{n+1}`` against the seabed: time of impact,
   reflection, rest of the step, safety projection (``features.collision``); without it,
   ``x_{n+1} = x_n + dt v_{n+1}``. Moored nodes are pulled back within their line.
4. **surface** — ``z <= -radius`` (``features.surface``), and the world's horizontal edges.
5. **battery** — drain from thrust power, hotel load and the emitter.
6. **contaminants** — droplets released, moved and surfaced (``features.contaminants``), then
   the slick mesh (``features.slick``) fed with the oil that surfaced.
7. **tick** — ``tick += 1``, ``time += dt``.

A switched-off feature, or a sub-model with nothing to do, costs nothing. The step never
mutates ``state``; the physics draws no random numbers (``rng`` goes to the contaminants and
the slick), so the same seed gives the same run.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from shoal.world.bodies import BodyState
from shoal.world.physics import bounds, energy
from shoal.world.physics.dynamics import advance

if TYPE_CHECKING:
    from shoal.world.actions import Actions
    from shoal.world.model import Model
    from shoal.world.state import State


def step(model: Model, state: State, actions: Actions, rng: np.random.Generator) -> State:
    """Advance the world by ``model.dt`` seconds; see the module docstring for the phases."""
    b = model.bodies
    s = state.bodies
    f = model.features
    dt = float(model.dt)
    pos0 = s.agent_pos
    vel0 = s.agent_vel

    # 1. act
    powered = s.agent_alive & (s.agent_battery > 0.0)
    acting = powered & actions.present
    emitting = np.where(actions.emit_set & acting, actions.emit, s.agent_emitting)
    emitting &= b.agent_emitter & powered
    battery = s.agent_battery
    docked = s.agent_docked
    if f.docking and actions.dock.max(initial=-1) >= 0:
        battery, docked = energy.dock(b, pos0, battery, actions.dock, acting, dt)
    elif docked.max(initial=-1) >= 0:
        docked = np.full_like(docked, -1)
    driving = acting & b.agent_mobile
    thrust_cmd = fin_cmd = None
    if driving.any():
        mask = driving[:, None]
        if actions.thrust.any():
            thrust_cmd = np.where(mask, actions.thrust, 0.0)
        if actions.fins.any():
            fin_cmd = np.where(mask, actions.fins, 0.0)

    # 2. dynamics
    water = model.water
    density = water.density_at(pos0[:, 2])
    current = None
    if f.currents and not water.current.is_still:
        current = water.current_at(pos0, state.time)
    motion = advance(
        b,
        vel0,
        s.agent_heading,
        s.agent_pitch,
        density,
        current,
        thrust_cmd,
        fin_cmd,
        float(model.gravity),
        dt,
    )
    vel = motion.vel
    if b.any_held:
        vel[b.agent_held] = 0.0
    if b.any_tethered:
        bounds.tether_velocity(
            pos0, vel, s.agent_anchor, b.agent_tether_length, dt, b.agent_tethered
        )

    # 3. collision
    radius = b.agent_radius
    if f.collision and model.collision is not None:
        pos, vel, impact, impact_normal = model.collision.resolve(
            pos0, vel, dt, radius, active=b.free_body if b.any_held else None
        )
    else:
        pos = pos0 + vel * dt
        impact = np.zeros(pos.shape[0], bool)
        impact_normal = np.zeros_like(pos)
    moved = []
    if b.any_tethered:
        pulled = bounds.tether_position(
            pos, s.agent_anchor, b.agent_tether_length, b.agent_tethered
        )
        if pulled is not None:
            moved.append(pulled)

    # 4. surface and world edges
    if f.surface:
        bounds.sea_surface(pos, vel, radius)
    walled = bounds.world_edges(pos, vel, radius, model.terrain.bounds, b.radius_max)
    if walled is not None:
        moved.append(walled)
    if moved and f.collision and model.collision is not None:
        # constraints moved these bodies after the sweep: make sure none ends inside the seabed
        model.collision.settle(pos, vel, radius, np.concatenate(moved), impact, impact_normal)
    if b.any_held:
        pos[b.agent_held] = pos0[b.agent_held]

    # 5. battery
    power = b.agent_hotel_power * s.agent_alive + b.agent_emit_power * emitting
    if motion.thrust_power is not None:
        power = power + b.agent_drain_coefficient * motion.thrust_power
    power = np.where(powered, power, 0.0)
    battery = energy.drain(battery, power, dt)

    bodies = BodyState(
        agent_pos=pos,
        agent_vel=vel,
        agent_heading=motion.heading,
        agent_pitch=motion.pitch,
        agent_battery=battery,
        agent_alive=s.agent_alive,
        agent_acc=(vel - vel0) * (1.0 / dt),
        agent_impact=impact,
        agent_impact_normal=impact_normal,
        agent_emitting=emitting,
        agent_docked=docked,
        agent_anchor=s.agent_anchor,
        agent_power=power,
    )

    # 6. contaminants and slick
    particles, slick = state.particles, state.slick
    surfaced = None
    if f.contaminants and getattr(model.contaminants, "active", False):
        from shoal.world.contaminants import step_particles

        particles, surfaced = step_particles(model, particles, rng)
    if f.slick and getattr(model.slick, "active", False):
        from shoal.world.slick import step_slick

        slick = step_slick(model, slick, surfaced, rng)

    # 7. tick
    return replace(
        state,
        tick=state.tick + 1,
        time=state.time + dt,
        bodies=bodies,
        particles=particles,
        slick=slick,
    )
