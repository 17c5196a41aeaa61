"""World step benchmark: step time per agent for N agents on a 257 x 257 random terrain.

Every sensor is carried by every kind (one emitting Explorer, the rest Supporters, as in the
paper), contaminants and the slick are on with a steady droplet source, every agent sends a
thrust-and-fins action each tick. For each N the script prints the mean time of
``step`` + ``compute_sensors`` per tick, per agent, and the share spent in collision, sensors
and contaminants (droplets + slick). Run: ``.venv/bin/python bench/world_step.py [N ...]``.

``--sensors`` and ``--no-contacts`` run a smaller world, e.g. the sensor set and physics of an
older commit, so that a before/after comparison times the same work on both sides.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from dataclasses import replace

import numpy as np

from shoal.world import contaminants as contaminants_module
from shoal.world import slick as slick_module
from shoal.world.actions import Actions
from shoal.world.assemble import make_model, make_state
from shoal.world.contaminants import ContaminantModel
from shoal.world.kinds import KindSpec
from shoal.world.model import Features
from shoal.world.physics.collision import CollisionModel
from shoal.world.sensors import SENSOR_NAMES, SensorModel, compute_sensors
from shoal.world.slick import SlickModel
from shoal.world.step import step
from shoal.world.terrain import random_terrain

SIZE = 512.0
TIMERS: dict[str, float] = defaultdict(float)


def timed(name: str, fn):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TIMERS[name] += time.perf_counter() - t0

    return wrapper


def timed_launch(sensor):
    """A launched sensor's start and finish, both charged to the sensor (None: no launch)."""
    if sensor.launch is None:
        return None
    name = f"sensor:{sensor.name}"
    start = timed(name, sensor.launch)
    return lambda model, state: timed(name, start(model, state))


def instrument() -> None:
    CollisionModel.resolve = timed("collision", CollisionModel.resolve)
    contaminants_module.step_particles = timed("contaminants", contaminants_module.step_particles)
    slick_module.step_slick = timed("contaminants", slick_module.step_slick)


def build(n: int, terrain, collision, sensors: tuple[str, ...], features: Features):
    kinds = (
        KindSpec("explorer", emits_signal=True, sensors=sensors),
        KindSpec("supporter", sensors=sensors),
    )
    names = ["explorer"] + ["supporter"] * (n - 1)
    source = SIZE / 2
    contaminants = ContaminantModel.from_config(
        {"sources": [{"position": [source, source, -45.0], "rate": 200.0}], "capacity": 2000},
        where="bench: contaminants",
    )
    slick = SlickModel.from_config({"capacity": 500}, where="bench: slick")
    sensor_model = SensorModel.from_config({}, {k.name: k for k in kinds}, where="bench: sensors")
    sensor_model = replace(sensor_model, catalog=tuple(
        replace(s, compute=timed(f"sensor:{s.name}", s.compute), launch=timed_launch(s))
        for s in sensor_model.catalog))
    model = make_model(
        terrain,
        kinds,
        names,
        sensors=sensor_model,
        contaminants=contaminants,
        slick=slick,
        collision=collision,
        features=features,
    )
    rng = np.random.default_rng(n)
    xy = rng.uniform(5.0, SIZE - 5.0, (n, 2))
    floor = terrain.height_at(xy)
    z = floor + 0.5 + rng.uniform(0.0, 1.0, n) * np.maximum(-floor - 1.5, 0.0)
    pos = np.column_stack([xy, np.minimum(z, -0.5)])
    state = make_state(model, pos, heading=rng.uniform(-np.pi, np.pi, n))
    return model, state, rng


def actions_for(n: int, rng: np.random.Generator) -> Actions:
    a = Actions.none(n)
    a.present[:] = True
    a.thrust[:] = rng.uniform(-1.0, 1.0, (n, 3))
    a.fins[:] = rng.uniform(-1.0, 1.0, (n, 2))
    a.emit[0] = a.emit_set[0] = True
    return a


def measure(n: int, terrain, collision, sensors: tuple[str, ...], features: Features,
            repeats: int = 3) -> dict:
    """Time ``steps`` ticks ``repeats`` times and keep the quietest repeat (shared machine)."""
    model, state, rng = build(n, terrain, collision, sensors, features)
    actions = actions_for(n, rng)
    steps = int(max(4, min(300, 20_000 // n)))
    for _ in range(max(3, steps // 10)):  # warm up: droplets released, caches filled
        state = step(model, state, actions, rng)
        compute_sensors(model, state, rng)
    best: dict | None = None
    for _ in range(repeats):
        TIMERS.clear()
        t_step = t_sense = 0.0
        for _ in range(steps):
            t0 = time.perf_counter()
            state = step(model, state, actions, rng)
            t1 = time.perf_counter()
            compute_sensors(model, state, rng)
            t2 = time.perf_counter()
            t_step += t1 - t0
            t_sense += t2 - t1
        total = (t_step + t_sense) / steps
        if best is not None and total * 1e3 >= best["total_ms"]:
            continue
        best = {
            "n": n,
            "steps": steps,
            "total_ms": total * 1e3,
            "per_agent_us": total / n * 1e6,
            "physics_ms": (t_step - TIMERS["collision"] - TIMERS["contaminants"]) / steps * 1e3,
            "collision_ms": TIMERS["collision"] / steps * 1e3,
            "collision": TIMERS["collision"] / steps / total,
            "sensors": t_sense / steps / total,
            "contaminants": TIMERS["contaminants"] / steps / total,
            "per_sensor_ms": {
                k.split(":", 1)[1]: v / steps * 1e3
                for k, v in TIMERS.items()
                if k.startswith("sensor:")
            },
        }
    near = model.collision.candidates(
        state.bodies.agent_pos, state.bodies.agent_pos, model.bodies.agent_radius
    )
    best["near_seabed"] = float(near.mean())
    best["droplets"] = int(state.particles.particle_active.sum())
    return best


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("counts", nargs="*", type=int, metavar="N",
                    help="agent counts (default: 10 11 100 1000 10000)")
    ap.add_argument("--sensors", default=",".join(SENSOR_NAMES), metavar="NAME,...",
                    help="the built-in sensors every kind carries (default: all of them, "
                         f"{','.join(SENSOR_NAMES)})")
    ap.add_argument("--no-contacts", action="store_true",
                    help="switch agent-agent contacts off ([features] contacts = false)")
    args = ap.parse_args(argv)
    counts = args.counts or [10, 11, 100, 1000, 10_000]
    if any(n < 1 for n in counts):
        ap.error(f"agent counts must be at least 1, got {counts}")
    sensors = tuple(name for name in args.sensors.split(",") if name)
    unknown = [name for name in sensors if name not in SENSOR_NAMES]
    if unknown or not sensors:
        ap.error(f"--sensors: unknown sensor(s) {unknown or args.sensors!r}; built-ins: "
                 f"{', '.join(SENSOR_NAMES)}")
    features = Features(contacts=not args.no_contacts)
    t0 = time.perf_counter()
    terrain = random_terrain(
        257, SIZE, SIZE, 0.6, np.random.default_rng(7), depth=40.0, relief=30.0
    )
    collision = CollisionModel.build(terrain)
    print(f"terrain 257 x 257 over {SIZE:g} m, BVH built in {time.perf_counter() - t0:.2f} s; "
          f"{len(sensors)} sensors, contacts {'off' if args.no_contacts else 'on'}")
    instrument()
    header = (
        f"{'N':>6} {'steps':>5} {'step+sense ms':>13} {'us/agent':>9} {'bodies ms':>9} "
        f"{'coll. ms':>8} {'collision':>9} {'sensors':>8} {'contam.':>8} {'near bed':>8} "
        f"{'droplets':>8}"
    )
    print(header)
    print("-" * len(header))
    rows = []
    for n in counts:
        r = measure(n, terrain, collision, sensors, features)
        rows.append(r)
        print(
            f"{r['n']:>6} {r['steps']:>5} {r['total_ms']:>13.3f} {r['per_agent_us']:>9.2f} "
            f"{r['physics_ms']:>9.3f} {r['collision_ms']:>8.3f} {r['collision']:>9.1%} "
            f"{r['sensors']:>8.1%} "
            f"{r['contaminants']:>8.1%} {r['near_seabed']:>8.1%} {r['droplets']:>8}"
        )
    print(
        "step+sense: step() plus compute_sensors() with the chosen sensors, per tick (quietest of "
        "3 repeats); bodies: the step without collision and contaminants; coll.: collision; "
        "shares are of step+sense. Target: 1000 agents under 2 ms (at least under 5 ms)."
    )
    names = sorted(rows[0]["per_sensor_ms"], key=lambda k: -rows[-1]["per_sensor_ms"][k])
    print("\nsensor families, ms per tick:")
    print(f"{'N':>6} " + " ".join(f"{k[:9]:>9}" for k in names))
    for r in rows:
        print(f"{r['n']:>6} " + " ".join(f"{r['per_sensor_ms'][k]:>9.3f}" for k in names))
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
