"""Issue 15's chaos run, small: SIGKILL half a realtime swarm at random times; nothing else goes.

``bench/chaos.py`` (50 agents, with the deadline-miss figures beside the pause probe's) run
here with 16 agents for 8 s of realtime at 10 ms: ``shoal run`` kills 8 of them, each alone in
its process, at times a seeded generator drew. Asserted: the launcher ends with status 0; no
process but the killed ones ended before the world stopped; each death is on world/events, in
the analyzer's run log and in its ``alive`` metric exactly once; the run log has every tick
and every agent, the victims dead and the survivors alive at the end. (No timed thresholds:
the deadline misses are the bench's figures.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import chaos  # noqa: E402 - bench/chaos.py

pytestmark = pytest.mark.integration

N = 16


def test_killing_half_the_swarm_loses_nothing_but_the_killed(tmp_path):
    kills, outcome = chaos.run(n=N, fraction=0.5, seconds=8.0, seed=15, folder=tmp_path,
                               per_process=4)
    assert len({victim for _, victim in kills}) == N // 2
    failed = {what: figures for what, held, figures in chaos.checks(kills, outcome, N)
              if not held}
    assert not failed, (failed, outcome.out[-3000:])
