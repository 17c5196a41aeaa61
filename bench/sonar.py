"""Sonar benchmark: what commanding the sonar costs against the always-on sonar, same run.

N sonar-carrying agents over a 257 x 257 random terrain; per tick ``step`` then the sonar's
compute, for four action patterns measured in alternation (the quietest of ``--repeats``):

- ``always on``: no sonar field (the baseline, what every run without pings does);
- ``ping every tick``: every agent sends ``sonar_ping`` each tick (the fan centred);
- ``ping 1 in 10``: every agent pings every tenth tick (the others read "no reading");
- ``steered pings``: every agent pings each tick with the fan turned at random within
  ``steer_max`` (its own trigonometry; a beam turned away from the seabed marches its whole
  ``max_range`` before it reads "nothing", which is the physics' cost, not the command's).

Prints ms per tick and the ratio to ``always on``.
Run: ``.venv/bin/python bench/sonar.py [N ...] [--ticks T] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from shoal.world.actions import Actions
from shoal.world.assemble import make_model, make_state
from shoal.world.kinds import KindSpec
from shoal.world.physics.collision import CollisionModel
from shoal.world.sensors import SensorModel
from shoal.world.sensors.sonar import sonar
from shoal.world.step import step
from shoal.world.terrain import random_terrain

SIZE = 512.0
PATTERNS = ("always on", "ping every tick", "ping 1 in 10", "steered pings")


def build(n: int, terrain, collision):
    kinds = (KindSpec("auv", sensors=("sonar", "battery")),)
    sensors = SensorModel.from_config({}, {k.name: k for k in kinds}, where="bench: sensors")
    model = make_model(terrain, kinds, ["auv"] * n, sensors=sensors, collision=collision)
    rng = np.random.default_rng(n)
    xy = rng.uniform(5.0, SIZE - 5.0, (n, 2))
    floor = terrain.height_at(xy)
    z = np.minimum(floor + 0.5 + rng.uniform(0.0, 1.0, n) * np.maximum(-floor - 1.5, 0.0), -0.5)
    state = make_state(model, np.column_stack([xy, z]), heading=rng.uniform(-np.pi, np.pi, n))
    return model, state, rng


def actions(n: int, pattern: str, tick: int, rng: np.random.Generator) -> Actions:
    a = Actions.none(n)
    a.present[:] = True
    a.thrust[:, 0] = 0.3
    if pattern != "always on":
        a.sonar_set[:] = True
        a.sonar_ping[:] = pattern != "ping 1 in 10" or tick % 10 == 0
    if pattern == "steered pings":
        a.sonar_steer[:] = rng.uniform(-1.0, 1.0, (n, 2))
    return a


def measure(n: int, terrain, collision, ticks: int, repeats: int) -> dict[str, float]:
    """ms per tick (step + the sonar's compute) of each pattern, the quietest repeat."""
    best = dict.fromkeys(PATTERNS, float("inf"))
    for _ in range(repeats):
        for pattern in PATTERNS:  # alternate: the machine's load drifts across the run
            model, state, rng = build(n, terrain, collision)
            plan = [actions(n, pattern, t, rng) for t in range(ticks)]
            state = step(model, state, plan[0], rng)
            sonar(model, state, rng)  # warm: kernels, the sensor plan
            t0 = time.perf_counter()
            for a in plan:
                state = step(model, state, a, rng)
                sonar(model, state, rng)
            best[pattern] = min(best[pattern], (time.perf_counter() - t0) / ticks * 1e3)
    return best


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("counts", nargs="*", type=int, metavar="N",
                    help="agent counts (default: 100 1000)")
    ap.add_argument("--ticks", type=int, default=100, help="ticks per measurement (100)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats, the quietest kept (3)")
    args = ap.parse_args(argv)
    counts = args.counts or [100, 1000]
    if any(n < 1 for n in counts) or args.ticks < 1 or args.repeats < 1:
        ap.error("agent counts, --ticks and --repeats must be at least 1")
    terrain = random_terrain(257, SIZE, SIZE, 0.6, np.random.default_rng(7), depth=40.0,
                             relief=30.0)
    collision = CollisionModel.build(terrain)
    print(f"{'N':>6} " + " ".join(f"{p:>16}" for p in PATTERNS) + "   (ms per tick; ratio)")
    for n in counts:
        r = measure(n, terrain, collision, args.ticks, args.repeats)
        base = r["always on"]
        print(f"{n:>6} " + " ".join(f"{r[p]:>8.3f} ({r[p] / base:4.2f})" for p in PATTERNS))
    print("step() + the sonar's compute per tick, quietest of the repeats; the ratio is to the "
          "always-on sonar measured in the same run (a shared, loaded machine: compare ratios)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
