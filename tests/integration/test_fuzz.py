"""Issue 15's fuzz run, small: hostile messages on every inbound key while agents run.

``bench/fuzz.py`` (the full 100 000 messages, with RSS figures) run here with a few thousand:
world, router, analyzer and the default scenario's 11 agents as real processes on loopback, a
seeded generator's random bytes, truncated and wrongly typed messages, NaN/Inf, huge arrays,
deep nesting, oversized payloads, bad and unknown ids and other agents' messages for refused
ticks on ``act/*``, ``tx/*``, ``eval/*``, ``world/state``, ``world/clock``, ``world/events``,
``router/links`` and the ``world/join``, ``world/ctl``, ``world/terrain``, ``sense/*`` and
``router/stats`` queries. Asserted: nothing crashed, no non-finite value in a real state,
every query answered, every message counted by the role that read it (exactly), no lockstep
tick missed. (Memory is the bench's figure: no timed or sized thresholds here.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import fuzz  # noqa: E402 - bench/fuzz.py

pytestmark = pytest.mark.integration


def test_hostile_messages_on_every_inbound_key_are_answered_or_counted(tmp_path):
    result = fuzz.run(count=3000, rate=1500.0, seed=15, warmup=2.0, folder=tmp_path)
    found = {what: (held, figures) for what, held, figures in fuzz.checks(result, 1e9)}
    failed = {what: figures for what, (held, figures) in found.items()
              if not held and not what.startswith("RSS")}
    assert not failed, failed
    assert sum(result.tally.families.values()) == 3000
    assert set(result.tally.families) >= {"bytes", "truncated", "wrong_type", "non_finite",
                                          "huge_array", "deep", "oversized", "bad_id",
                                          "other_agent", "query"}
