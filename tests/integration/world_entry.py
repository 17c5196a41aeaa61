"""Run ``shoal.world.process.main`` with a loopback test config (listen endpoint, no multicast)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from runtime_world_support import peer_config  # noqa: E402
from shoal.world.process import main  # noqa: E402

if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("scenario", nargs="?")
    p.add_argument("--listen", required=True)
    p.add_argument("--sim")
    p.add_argument("--mode")
    p.add_argument("--ticks", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--cycle", type=float)
    p.add_argument("--join-timeout", type=float)
    a = p.parse_args()
    sys.exit(main(a.scenario, sim=a.sim, mode=a.mode, ticks=a.ticks, seed=a.seed, cycle=a.cycle,
                  join_timeout=a.join_timeout, config=peer_config(listen=a.listen)))
