"""Sensors benchmark: ``.venv/bin/python bench/sensors.py [--agents 1000] [--repeat 50]``.

Builds a 257 x 257 random terrain, ``--agents`` agents spread over it 2–20 m above the seabed,
every agent carrying every sensor, one emitting Explorer plus ``--beacons`` emitting anchored
nodes on the seabed, and a few thousand oil droplets; then prints the time (the fastest of
``--repeat`` runs) of ``compute_sensors``, of each sensor alone, and of building every agent's
dict with ``encode_all``, plus ``msgpack.packb`` of those dicts for scale. With
``--scenario NAME`` it instead times that scenario's whole tick as the world runs it (``step``
with every agent thrusting, ``compute_sensors``, ``encode_all``) and reports the cycles per
second those leave room for. Speed lives here, never in the tests: no numbers are asserted.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import replace

import msgpack
import numpy as np

from shoal.world.bodies import BodyModel, initial_bodies
from shoal.world.contaminants import ContaminantModel, initial_particles
from shoal.world.kinds import KindSpec
from shoal.world.model import Features, Model
from shoal.world.sensors import SENSOR_NAMES, SensorModel, compute_sensors
from shoal.world.state import State
from shoal.world.terrain import random_terrain
from shoal.world.water import WaterModel


def build(n: int, beacons: int, size: float, droplets: int, seed: int = 1) -> tuple[Model, State]:
    """The benchmark world: ``n`` agents (the last ``beacons`` are anchored, emitting nodes)."""
    rng = np.random.default_rng(seed)
    terrain = random_terrain(257, size, size, roughness=0.5, rng=rng, depth=40.0, relief=25.0)
    kinds = [
        KindSpec.from_config("auv", {"sensors": list(SENSOR_NAMES)}, where="bench"),
        KindSpec.from_config("node", {"mobile": False, "anchored": True, "emits_signal": True,
                                      "sensors": list(SENSOR_NAMES)}, where="bench"),
    ]
    names = ["auv"] * (n - beacons) + ["node"] * beacons
    bodies = BodyModel.from_kinds(kinds, names)
    xy = rng.uniform(0.0, size, (n, 2))
    floor = terrain.height_at(xy)
    altitude = np.where(np.array(names) == "node", 1.0, rng.uniform(2.0, 20.0, n))
    pos = np.c_[xy, np.minimum(floor + altitude, -1.0)]
    contaminants = ContaminantModel()
    model = Model(
        dt=0.01, gravity=9.81, terrain=terrain, water=WaterModel(), bodies=bodies,
        collision=None, contaminants=contaminants, slick=None,
        sensors=SensorModel.from_config({}, kinds, where="bench: sensors"),
        features=Features(slick=False),
    )
    emitting = np.zeros(n, bool)
    emitting[0] = True
    emitting[n - beacons:] = True
    state_b = replace(initial_bodies(bodies, pos, rng.uniform(-np.pi, np.pi, n)),
                      agent_emitting=emitting,
                      agent_vel=rng.normal(0.0, 0.5, (n, 3)),
                      agent_acc=rng.normal(0.0, 0.2, (n, 3)))
    p = initial_particles(contaminants)
    drop_xy = rng.uniform(0.0, size, (droplets, 2))
    drop_pos = np.c_[drop_xy, terrain.height_at(drop_xy) + rng.uniform(0.0, 30.0, droplets)]
    p = replace(p, particle_pos=drop_pos, particle_vel=np.zeros((droplets, 3)),
                particle_active=np.ones(droplets, bool), particle_radius=np.full(droplets, 2e-4),
                particle_age=np.zeros(droplets), particle_source=np.zeros(droplets, np.int32))
    return model, State(tick=0, time=0.0, bodies=state_b, particles=p, slick=None)


def best_ms(fn: Callable[[], object], repeat: int) -> float:
    """Fastest wall time of ``fn()`` in ms over ``repeat`` runs (after one warm-up).

    The fastest run is the least disturbed by other processes on a shared machine.
    """
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def scenario_tick(name: str, repeat: int) -> None:
    """Print the median and best time of a scenario's tick: step, sensors, encode_all."""
    from shoal.scenarios import load
    from shoal.world.actions import Actions
    from shoal.world.build import build_initial_state, build_model
    from shoal.world.step import step

    scenario = load(name)
    t0 = time.perf_counter()
    model = build_model(scenario)
    state = build_initial_state(model, scenario)
    built = time.perf_counter() - t0
    n = model.num_agents
    rng = np.random.default_rng(0)
    actions = Actions.none(n)
    actions.present[:] = True
    actions.thrust[:] = rng.uniform(-0.5, 0.5, (n, 3))
    actions.fins[:] = rng.uniform(-0.5, 0.5, (n, 2))
    actions.emit[:] = actions.emit_set[:] = True  # the emitting kinds emit
    ids = list(range(n))
    parts: dict[str, list[float]] = {"step": [], "compute_sensors": [], "encode_all": []}
    for tick in range(repeat + 20):
        t0 = time.perf_counter()
        state = step(model, state, actions, rng)
        t1 = time.perf_counter()
        readings = compute_sensors(model, state, rng)
        t2 = time.perf_counter()
        readings.encode_all(ids)
        t3 = time.perf_counter()
        if tick >= 20:  # the first ticks fill caches
            for key, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2), strict=True):
                parts[key].append(dt)
    total = np.sum([parts[k] for k in parts], axis=0)
    print(f"scenario {scenario.simulation.name}: {n} agents, built in {built:.2f} s; "
          f"{repeat} ticks, median / best in us")
    for key, times in parts.items():
        print(f"  {key:16s} {1e6 * np.median(times):8.1f} {1e6 * np.min(times):8.1f}")
    print(f"  {'tick':16s} {1e6 * np.median(total):8.1f} {1e6 * np.min(total):8.1f}  "
          f"(room for {1.0 / np.median(total):.0f} cycles/s)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=1000)
    parser.add_argument("--beacons", type=int, default=10)
    parser.add_argument("--size", type=float, default=512.0, help="terrain side, m")
    parser.add_argument("--droplets", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=50)
    parser.add_argument("--scenario", help="time this scenario's whole tick instead")
    args = parser.parse_args(argv)
    if args.scenario:
        scenario_tick(args.scenario, max(args.repeat, 50))
        return 0
    model, state = build(args.agents, args.beacons, args.size, args.droplets)
    rng = np.random.default_rng(0)
    print(f"{args.agents} agents, {args.beacons} beacons + 1 emitter, 257x257 terrain "
          f"{args.size:g} m, {args.droplets} droplets; best of {args.repeat}")
    for sensor in model.sensors.catalog:
        fn = sensor.compute
        print(f"  {sensor.name:14s} "
              f"{best_ms(lambda fn=fn: fn(model, state, rng), args.repeat):7.3f} ms")
    total = best_ms(lambda: compute_sensors(model, state, rng), args.repeat)
    print(f"  compute_sensors {total:6.3f} ms")
    readings = compute_sensors(model, state, rng)
    ids = list(range(args.agents))
    encode = best_ms(lambda: readings.encode_all(ids), args.repeat)
    print(f"  encode_all      {encode:6.3f} ms ({1e3 * encode / args.agents:.2f} us/agent)")
    dicts = readings.encode_all(ids)
    pack = best_ms(lambda: [msgpack.packb(d) for d in dicts], args.repeat)
    size = sum(len(msgpack.packb(d)) for d in dicts) / len(dicts)
    print(f"  msgpack.packb   {pack:6.3f} ms (for scale; {size:.0f} bytes/agent)")
    detections = readings.signal["signal_receiver"].size
    print(f"  signal detections this tick: {detections}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
