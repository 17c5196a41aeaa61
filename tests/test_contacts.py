"""Agent–agent contacts against the closed forms of a sphere–sphere impact."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.world.actions import Actions
from shoal.world.assemble import make_model, make_state
from shoal.world.kinds import KindSpec
from shoal.world.model import Features
from shoal.world.physics.contacts import candidate_pairs
from shoal.world.step import step
from shoal.world.terrain import flat

DEEP = flat(400.0, 200.0, 200.0)


def ball(name="ball", mass=20.0, radius=0.3, **kw) -> KindSpec:
    """A neutrally buoyant sphere with no drag: between contacts it flies straight."""
    return KindSpec(name, mobile=False, mass=mass, radius=radius, volume=mass / 1027.0,
                    drag_coefficient=0.0, speed_max=100.0, **kw)


class Flight:
    """``steps`` steps with no actions: the last state, the closest approach of bodies 0 and 1,
    and every step's ``agent_contact``."""

    def __init__(self, model, state, steps: int) -> None:
        rng = np.random.default_rng(0)
        actions = Actions.none(model.num_agents)
        self.contacts, gaps = [], []
        for _ in range(steps):
            state = step(model, state, actions, rng)
            p = state.bodies.agent_pos
            gaps.append(np.linalg.norm(p[1] - p[0]))
            self.contacts.append(state.bodies.agent_contact)
        self.state, self.closest = state, min(gaps)


def momentum(model, state) -> np.ndarray:
    return (model.bodies.agent_mass[:, None] * state.bodies.agent_vel).sum(axis=0)


def energy(model, state) -> float:
    return float(0.5 * (model.bodies.agent_mass * (state.bodies.agent_vel**2).sum(1)).sum())


def pair(kinds, names, vel, restitution=1.0, pos=((90.0, 100.0, -200.0), (110.0, 100.0, -200.0))):
    model = make_model(DEEP, kinds, names, gravity=0.0, restitution=restitution,
                       features=Features(currents=False))
    return model, make_state(model, list(pos), vel=list(vel))


def test_two_spheres_driven_head_on_bounce_and_never_overlap():
    """Equal masses, elastic: the velocities swap, momentum and energy are kept."""
    model, state = pair((ball(),), ["ball", "ball"], [[1.5, 0, 0], [-1.5, 0, 0]])
    p0, e0 = momentum(model, state), energy(model, state)
    flight = Flight(model, state, 1000)
    state = flight.state
    assert flight.closest >= 0.6 - 1e-9  # without contacts they pass through each other
    assert state.bodies.agent_vel[0] == pytest.approx([-1.5, 0, 0], abs=1e-12)
    assert state.bodies.agent_vel[1] == pytest.approx([1.5, 0, 0], abs=1e-12)
    assert momentum(model, state) == pytest.approx(p0, abs=1e-12)
    assert energy(model, state) == pytest.approx(e0, rel=1e-12)


@pytest.mark.parametrize("restitution", [1.0, 0.5, 0.0])
def test_unequal_masses_follow_the_one_dimensional_impact_law(restitution):
    """v1' = (m1 v1 + m2 v2 + m2 e (v2 − v1)) / (m1 + m2), and the same for v2'."""
    heavy, light = ball("heavy", mass=60.0), ball("light", mass=20.0)
    v1, v2 = 1.0, -2.0
    model, state = pair((heavy, light), ["heavy", "light"], [[v1, 0, 0], [v2, 0, 0]],
                        restitution)
    p0 = momentum(model, state)
    flight = Flight(model, state, 1000)
    state = flight.state
    contacts = sum(int((c >= 0).sum()) for c in flight.contacts)
    m1, m2, e = 60.0, 20.0, restitution
    want1 = (m1 * v1 + m2 * v2 + m2 * e * (v2 - v1)) / (m1 + m2)
    want2 = (m1 * v1 + m2 * v2 + m1 * e * (v1 - v2)) / (m1 + m2)
    assert state.bodies.agent_vel[:, 0] == pytest.approx([want1, want2], abs=1e-12)
    assert momentum(model, state) == pytest.approx(p0, abs=1e-12)
    assert contacts >= 2


def test_an_oblique_contact_keeps_the_tangential_velocity():
    """Glancing at 45°: only the velocity along the line of centres changes."""
    model, state = pair((ball(),), ["ball", "ball"], [[1.0, 0, 0], [0, 0, 0]],
                        pos=((90.0, 100.0, -200.0), (100.0, 100.0 + 0.6 * np.sqrt(0.5), -200.0)))
    v = Flight(model, state, 1500).state.bodies.agent_vel
    # at contact the line of centres is n = (1, 1, 0)/√2: body 1 takes (v0·n) n, body 0 the rest
    assert v[1] == pytest.approx([0.5, 0.5, 0.0], abs=1e-9)
    assert v[0] == pytest.approx([0.5, -0.5, 0.0], abs=1e-9)
    assert (v[0] + v[1]) == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)


def test_a_node_held_in_place_reflects_a_vehicle_and_stays():
    node = KindSpec("node", anchored=True, mass=50.0, radius=0.4)
    model, state = pair((ball(), node), ["ball", "node"], [[1.0, 0, 0], [0, 0, 0]])
    fixed = state.bodies.agent_pos[1].copy()
    flight = Flight(model, state, 2000)
    state, closest = flight.state, flight.closest
    hit_by = {int(x) for c in flight.contacts for x in c[c >= 0]}
    assert state.bodies.agent_vel[0] == pytest.approx([-1.0, 0, 0], abs=1e-12)
    assert state.bodies.agent_pos[1] == pytest.approx(fixed, abs=0.0)
    assert closest >= 0.7 - 1e-9 and hit_by == {0, 1}


def test_the_contact_says_with_whom_and_sets_the_impact():
    model, state = pair((ball(),), ["ball", "ball"], [[2.0, 0, 0], [-2.0, 0, 0]])
    rng = np.random.default_rng(0)
    for _ in range(600):
        state = step(model, state, Actions.none(2), rng)
        b = state.bodies
        if (b.agent_contact >= 0).any():
            break
    assert b.agent_contact.tolist() == [1, 0]
    assert b.agent_impact.tolist() == [True, True]
    assert b.agent_impact_normal[0] == pytest.approx([-1.0, 0.0, 0.0])
    assert b.agent_impact_normal[1] == pytest.approx([1.0, 0.0, 0.0])


def test_a_thousand_bodies_keep_momentum_and_do_not_overlap():
    rng = np.random.default_rng(7)
    n = 1000  # in a 20 m cube: ~ one body per 8 m³, thousands of contacts in 2 s
    pos = np.column_stack([rng.uniform(90, 110, n), rng.uniform(90, 110, n),
                           rng.uniform(-210, -190, n)])
    keep = np.ones(n, bool)  # drop starting overlaps, they are not what is tested here
    for i in range(n):
        if keep[i]:
            close = np.linalg.norm(pos - pos[i], axis=1) < 0.7
            close[i] = False
            keep &= ~close
    pos = pos[keep]
    model = make_model(DEEP, (ball(),), n=pos.shape[0], gravity=0.0,
                       features=Features(currents=False))
    state = make_state(model, pos, vel=rng.normal(0.0, 1.0, pos.shape))
    p0, e0 = momentum(model, state), energy(model, state)
    contacts = 0
    rng_step = np.random.default_rng(0)
    actions = Actions.none(model.num_agents)
    for _ in range(200):
        state = step(model, state, actions, rng_step)
        contacts += int((state.bodies.agent_contact >= 0).sum())
    p = state.bodies.agent_pos
    pairs = candidate_pairs(p, p, model.bodies.agent_radius)
    gaps = np.linalg.norm(p[pairs[:, 1]] - p[pairs[:, 0]], axis=1)
    assert contacts > 50
    assert gaps.min(initial=1.0) >= 0.6 - 1e-6
    assert momentum(model, state) == pytest.approx(p0, abs=1e-9)
    assert energy(model, state) == pytest.approx(e0, rel=1e-9)


def test_broad_phase_finds_every_touching_pair():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 10, (300, 3))
    radius = np.full(300, 0.4)
    got = {tuple(p) for p in candidate_pairs(pos, pos, radius).tolist()}
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    want = {(i, j) for i in range(300) for j in range(i + 1, 300) if d[i, j] <= 0.8}
    assert want <= got


def test_switched_off_they_pass_through():
    model = make_model(DEEP, (ball(),), ["ball", "ball"], gravity=0.0,
                       features=Features(currents=False, contacts=False))
    state = make_state(model, [(90.0, 100.0, -200.0), (110.0, 100.0, -200.0)],
                       vel=[[1.5, 0, 0], [-1.5, 0, 0]])
    flight = Flight(model, state, 1000)
    assert flight.closest < 0.05 and flight.state.bodies.agent_vel[0, 0] == 1.5
