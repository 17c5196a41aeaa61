"""The pure world step: ``step(model, state, actions, rng) -> State``.

Phases, always in this order (as in ARGoS: act, then physics, then the rest of the world):

1. **act** — only validated :class:`~shoal.world.actions.Actions` reach here. An agent can act
   when its process is alive, its battery is not empty and it sent an action this tick. The
   emitter switch is updated (emitters only); docking transfers battery energy from vehicles to
   the anchored nodes they dock with (``features.docking``); the sonar's pings and fan offsets
   are taken (:mod:`shoal.world.sensors.sonar_command`).
2. **dynamics** — water density and current at each body, fins, gravity and buoyancy, thrust,
   drag relative to the current (``features.currents``), the speed cap
   (:mod:`shoal.world.physics.dynamics`). Bodies that cannot act get no thrust and no fins:
   dead or exhausted agents drift. Nodes held in place keep zero velocity; moored nodes lose
   the outward velocity of a taut line.
3. **collision** — the sweep from ``x_n`` with ``v_{n+1}`` against the seabed: time of impact,
   reflection, rest of the step, safety projection (``features.collision``); without it,
   ``x_{n+1} = x_n + dt v_{n+1}``. Moored nodes are pulled back within their line.
   Then agent–agent **contacts** (``features.contacts``): bodies that meet during the step
   bounce off each other with the same restitution (:mod:`shoal.world.physics.contacts`).
4. **surface** — ``z <= -radius`` (``features.surface``), and the world's horizontal edges.
5. **battery** — drain from thrust power, hotel load, the emitter, the sonar's pings and the
   oil tools.
6. **contaminants** — droplets released, moved and surfaced (``features.contaminants``), then
   the slick mesh (``features.slick``) fed with the oil that surfaced, then the dissolved
   field (``[dissolved]``, ``features.dissolved``): sources, advection by the current,
   diffusion.
7. **oil response** — skimmers and dispersant sprayers switched on this tick act on the slick
   at the bodies' new positions (:mod:`shoal.world.slick.response`; their power is drawn in
   phase 5).
8. **tick** — ``tick += 1``, ``time += dt``.

Each phase is one function below, called by :func:`step` in this order (the tick is its
return). A switched-off feature, or a sub-model with nothing to do, costs nothing. The step never
mutates ``state``; the physics draws no random numbers (``rng`` goes to the contaminants and
the slick), so the same seed gives the same run.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from shoal.world.bodies import BodyState
from shoal.world.physics import bounds, energy
from shoal.world.physics.contacts import collide_agents
from shoal.world.physics.dynamics import Motion, advance
from shoal.world.sensors import sonar_command
from shoal.world.slick.response import respond, switched_on

if TYPE_CHECKING:
    from shoal.world.actions import Actions
    from shoal.world.contaminants import ParticleState
    from shoal.world.dissolved import DissolvedState
    from shoal.world.model import Model
    from shoal.world.sensors.sonar_command import SonarCommand
    from shoal.world.slick import SlickState
    from shoal.world.state import State


class Intent(NamedTuple):
    """What the act phase leaves for the others: who acts, and with which commands."""

    powered: np.ndarray  # (N,) alive with battery left
    emitting: np.ndarray  # (N,) the emitter switch after this tick's actions
    battery: np.ndarray  # (N,) after docking transfers, before this tick's drain
    docked: np.ndarray  # (N,) the node each vehicle is docked with, -1: none
    thrust_cmd: np.ndarray | None  # (N, 3) or None: nobody thrusts
    fin_cmd: np.ndarray | None  # (N, k) or None: no fin moves
    sonar: SonarCommand | None  # the sonar's pings and fan offsets, None: always on, centred
    tools: dict[str, np.ndarray]  # oil-response tool -> (N,) bool switched on (empty: none)


class Swept(NamedTuple):
    """Where the collision phase put the bodies (the arrays the later phases adjust in place)."""

    pos: np.ndarray
    vel: np.ndarray
    impact: np.ndarray
    impact_normal: np.ndarray
    moved: list[np.ndarray]  # indices of bodies a constraint moved after the sweep


def step(model: Model, state: State, actions: Actions, rng: np.random.Generator) -> State:
    """Advance the world by ``model.dt`` seconds; see the module docstring for the phases."""
    dt = float(model.dt)
    s = state.bodies
    intent = act(model, s, actions, dt, state.sonar)
    motion = dynamics(model, state, intent, dt)
    swept = collide(model, s, motion.vel, dt)
    contact = touch(model, s, swept, dt)
    surface_and_edges(model, s, swept)
    battery, power = drain_battery(model, s, intent, motion, dt)
    bodies = BodyState(
        agent_pos=swept.pos,
        agent_vel=swept.vel,
        agent_heading=motion.heading,
        agent_pitch=motion.pitch,
        agent_battery=battery,
        agent_alive=s.agent_alive,
        agent_acc=(swept.vel - s.agent_vel) * (1.0 / dt),
        agent_impact=swept.impact,
        agent_impact_normal=swept.impact_normal,
        agent_emitting=intent.emitting,
        agent_docked=intent.docked,
        agent_anchor=s.agent_anchor,
        agent_power=power,
        agent_contact=contact,
    )
    particles, slick = contaminants(model, state, rng)
    dissolved = dissolve(model, state, dt)
    if intent.tools:
        slick, dissolved = respond(model, slick, dissolved, swept.pos, intent.tools, dt)
    return replace(
        state,
        tick=state.tick + 1,
        time=state.time + dt,
        bodies=bodies,
        particles=particles,
        slick=slick,
        dissolved=dissolved,
        sonar=intent.sonar,
    )


def act(model: Model, s: BodyState, actions: Actions, dt: float,
        sonar: SonarCommand | None = None) -> Intent:
    """Phase 1: who can act, the emitter switch, docking, the commands that drive, the sonar."""
    b, f = model.bodies, model.features
    powered = s.agent_alive & (s.agent_battery > 0.0)
    acting = powered & actions.present
    emitting = np.where(actions.emit_set & acting, actions.emit, s.agent_emitting)
    emitting &= b.agent_emitter & powered
    battery = s.agent_battery
    docked = s.agent_docked
    if f.docking and actions.dock.max(initial=-1) >= 0:
        battery, docked = energy.dock(b, s.agent_pos, battery, actions.dock, acting, dt)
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
    sonar = sonar_command.command(model, sonar, actions, acting)
    tools = switched_on(model.oil_tools, actions, acting)
    return Intent(powered, emitting, battery, docked, thrust_cmd, fin_cmd, sonar, tools)


def dynamics(model: Model, state: State, intent: Intent, dt: float) -> Motion:
    """Phase 2: the new velocity and attitude; held nodes stay still, taut lines hold."""
    b, s = model.bodies, state.bodies
    pos0 = s.agent_pos
    water = model.water
    density = water.density_at(pos0[:, 2])
    current = None
    if model.features.currents and not water.current.is_still:
        current = water.current_at(pos0, state.time)
    motion = advance(
        b,
        s.agent_vel,
        s.agent_heading,
        s.agent_pitch,
        density,
        current,
        intent.thrust_cmd,
        intent.fin_cmd,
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
    return motion


def collide(model: Model, s: BodyState, vel: np.ndarray, dt: float) -> Swept:
    """Phase 3: the sweep against the seabed (or a free move), then the mooring lines."""
    b = model.bodies
    pos0 = s.agent_pos
    radius = b.agent_radius
    if model.features.collision and model.collision is not None:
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
    return Swept(pos, vel, impact, impact_normal, moved)


def touch(model: Model, s: BodyState, swept: Swept, dt: float) -> np.ndarray:
    """Phase 3, second part: agent–agent contacts, in place; the agent each one struck."""
    b = model.bodies
    if not model.features.contacts or b.num_agents < 2:
        none = s.agent_contact.max(initial=-1) < 0
        return s.agent_contact if none else np.full(b.num_agents, -1, dtype=np.int64)
    restitution = model.collision.restitution if model.collision is not None else 1.0
    contact, normal, count = collide_agents(s.agent_pos, swept.pos, swept.vel, b.agent_radius,
                                            b.agent_contact_inv_mass, restitution, dt)
    if count:
        hit = np.flatnonzero(contact >= 0)
        swept.impact[hit] = True
        swept.impact_normal[hit] = normal[hit]
        swept.moved.append(hit)
    return contact


def surface_and_edges(model: Model, s: BodyState, swept: Swept) -> None:
    """Phase 4: the sea surface and the world's edges, in place; no body ends in the seabed."""
    b = model.bodies
    pos, vel, moved = swept.pos, swept.vel, swept.moved
    radius = b.agent_radius
    if model.features.surface:
        bounds.sea_surface(pos, vel, radius)
    walled = bounds.world_edges(pos, vel, radius, model.terrain.bounds, b.radius_max)
    if walled is not None:
        moved.append(walled)
    if moved and model.features.collision and model.collision is not None:
        # constraints moved these bodies after the sweep: make sure none ends inside the seabed
        model.collision.settle(pos, vel, radius, np.concatenate(moved), swept.impact,
                               swept.impact_normal)
    if b.any_held:
        pos[b.agent_held] = s.agent_pos[b.agent_held]


def drain_battery(model: Model, s: BodyState, intent: Intent, motion: Motion,
                  dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Phase 5: the battery after thrust, hotel load, the emitter, pings and the oil tools."""
    b = model.bodies
    power = b.agent_hotel_power * s.agent_alive + b.agent_emit_power * intent.emitting
    if intent.sonar is not None:
        power = power + sonar_command.ping_power(model, intent.sonar, dt)
    if motion.thrust_power is not None:
        power = power + b.agent_drain_coefficient * motion.thrust_power
    if intent.tools:
        power = power + model.oil_tools.power(intent.tools)
    power = np.where(intent.powered, power, 0.0)
    return energy.drain(intent.battery, power, dt), power


def contaminants(model: Model, state: State,
                 rng: np.random.Generator) -> tuple[ParticleState, SlickState]:
    """Phase 6: droplets released, moved and surfaced, then the slick fed with that oil."""
    f = model.features
    particles, slick = state.particles, state.slick
    surfaced = None
    if f.contaminants and getattr(model.contaminants, "active", False):
        from shoal.world.contaminants import step_particles

        particles, surfaced = step_particles(model, particles, rng)
    if f.slick and getattr(model.slick, "active", False):
        from shoal.world.slick import step_slick

        slick = step_slick(model, slick, surfaced, rng)
    return particles, slick


def dissolve(model: Model, state: State, dt: float) -> DissolvedState | None:
    """Phase 6, last part: the dissolved field's sources, advection and diffusion."""
    if model.dissolved is None or state.dissolved is None or not model.features.dissolved:
        return state.dissolved
    from shoal.world.dissolved import step_dissolved

    water = model.water
    current = None
    if model.features.currents and not water.current.is_still:
        current = water.current_at
    return step_dissolved(model.dissolved, state.dissolved, dt, current)
