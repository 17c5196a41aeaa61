"""Issue 15's chaos run, small: SIGKILL half a realtime swarm at random times; nothing else goes.

``bench/chaos.py`` (50 agents, with the deadline-miss figures beside the pause probe's) run
here with 16 agents for 8 s of realtime at 10 ms: ``shoal run`` kills the 8 victims, each
alone in a Rust ``shoal-host``, in a random order at times a seeded generator drew, while the
8 survivors run in Python hosts (so both SDKs are in the run). Asserted: no process but the
killed ones ended before the world stopped and the launcher ends with status 0; each death is
on world/events, in the analyzer's run log and in its ``alive`` metric exactly once; nothing
else is lost: no re-join, every tick and every agent in the run log, the victims dead and the
survivors alive at the end, no Zenoh link of a live process closed while the world ticked.
Every process runs with a 4 s lease, so that none of this depends on the machine's load; no
timed thresholds (the deadline misses are the bench's figures).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from rust_support import rust_binary

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import chaos  # noqa: E402 - bench/chaos.py

pytestmark = pytest.mark.integration

N = 16


def test_killing_half_the_swarm_loses_nothing_but_the_killed(tmp_path):
    rust_binary()
    # a 4 s lease: on a machine loaded past a load average of ~30, shoal's 1 s one lets links
    # expire and tokens go (docs/hardening.md); what this test asserts must not hang on the load
    kills, outcome = chaos.run(n=N, fraction=0.5, seconds=8.0, seed=15, folder=tmp_path,
                               per_process=8, survivors="python", victims="rust", lease_ms=4000)
    assert len({victim for _, victim in kills}) == N // 2
    failed = {what: figures for what, held, figures in chaos.checks(kills, outcome, N)
              if not held}
    assert not failed, (failed, outcome.out[-3000:])
