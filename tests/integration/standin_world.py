"""A world process over a tiny stand-in engine (test fixture only, until the model lands).

Kinematics: pos += dt * thrust * 2 (alive agents that acted), state stays finite.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from runtime_world_support import peer_config  # noqa: E402
from shoal.world.actions import Actions  # noqa: E402
from shoal.world.process import serve  # noqa: E402
from shoal.world.runtime_engine import ClockSettings  # noqa: E402


@dataclasses.dataclass(frozen=True)
class _Noise:
    pressure: float = 0.0


@dataclasses.dataclass(frozen=True)
class _Model:
    noise: _Noise = _Noise()


class StandinEngine:
    def __init__(self, n: int, dt: float) -> None:
        self.n_agents = n
        self.dt = dt
        self.kind_names = ("explorer", "supporter")
        self.slot_kinds = tuple("explorer" if i == 0 else "supporter" for i in range(n))
        self.tick = 0
        self.time = 0.0
        self.pos = np.zeros((n, 3))
        self.pos[:, 0] = np.arange(n)
        self.pos[:, 2] = -10.0
        self.alive = np.ones(n, bool)
        self.model = _Model()

    def slot_info(self, i: int) -> dict[str, Any]:
        return {"pos": self.pos[i].tolist(), "heading": 0.0, "sensors": ["pressure"], "params": {}}

    def sense(self, ids):
        z = self.pos[:, 2]
        return [{"pressure": float(-z[i])} for i in ids]

    def step(self, actions: Actions) -> None:
        m = actions.present & self.alive
        self.pos[m] += self.dt * 2.0 * actions.thrust[m]
        self.tick += 1
        self.time = self.tick * self.dt

    def state_arrays(self):
        n = self.n_agents
        return {"kind": np.array([0] + [1] * (n - 1)), "pos": self.pos, "vel": np.zeros((n, 3)),
                "heading": np.zeros(n), "battery": np.ones(n), "alive": self.alive,
                "emitting": np.zeros(n, bool), "droplets": np.zeros((0, 3)),
                "slick": np.zeros((0, 3))}

    def collisions(self):
        return []

    def set_alive(self, ids, alive):
        self.alive[list(ids)] = alive

    def terrain_message(self):
        return {"v": 1, "nx": 2, "ny": 2, "origin": [0.0, 0.0], "spacing": [1.0, 1.0],
                "heights": np.full(4, -20.0).tobytes()}

    def check_param(self, path, value):
        from shoal.world.runtime_params import ParamError, replace_path
        try:
            replace_path(self.model, path, value)
        except ParamError as exc:
            return str(exc)
        return None

    def params(self):
        from shoal.world.runtime_params import scalar_leaves
        return scalar_leaves(self.model, "model")

    def set_param(self, path, value):
        from shoal.world.runtime_params import replace_path
        self.model = replace_path(self.model, path, value)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    p.add_argument("--sim", default="t")
    p.add_argument("--n", type=int, default=11)
    p.add_argument("--ticks", type=int, default=None)
    p.add_argument("--mode", default="lockstep")
    p.add_argument("--cycle", type=float, default=0.01)
    p.add_argument("--join-timeout", type=float, default=20.0)
    p.add_argument("--lockstep-timeout", type=float, default=1.0)
    a = p.parse_args()
    settings = ClockSettings(sim=a.sim, seed=1, mode=a.mode, cycle=a.cycle,
                             lockstep_timeout=a.lockstep_timeout, join_timeout=a.join_timeout,
                             max_ticks=a.ticks)
    return serve(StandinEngine(a.n, a.cycle), settings, peer_config(listen=a.listen))


if __name__ == "__main__":
    sys.exit(main())
