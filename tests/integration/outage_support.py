"""What the outage tests share: a watcher of the agents' acts, and the host of agents 2 and 3.

tests/integration/test_partitions.py (a hung host) and test_rejoin_by_id.py (a restarted
world) follow agent hosts through an outage with these.
"""

from __future__ import annotations

import os
import subprocess

from hostile_support import sdk_agents
from runtime_world_support import Watcher, start
from rust_support import rust_binary


class ActWatcher(Watcher):
    """A Watcher that also records each agent's acts (``act/*``): (tick, id)."""

    def __init__(self, sim: str, endpoint: str) -> None:
        super().__init__(sim, endpoint)
        import msgpack

        self.acts: list[tuple[int, int]] = []

        def on_act(sample) -> None:
            msg = msgpack.unpackb(sample.payload.to_bytes())
            with self.lock:
                self.acts.append((msg["tick"], msg["id"]))

        self._subs.append(self.session.declare_subscriber(f"{self.prefix}/act/*", on_act))

    def acted(self, agent: int) -> list[int]:
        with self.lock:
            return sorted({tick for tick, ident in self.acts if ident == agent})


def hung_host(language: str, endpoint: str, sim: str, log, env) -> subprocess.Popen:
    """The host of agents 2 and 3 in ``language``."""
    if language == "python":
        return start(sdk_agents(endpoint, sim, "supporter", 2, 2), log, env)
    argv = [str(rust_binary()), "supporter", "--id", "2", "--count", "2", "--sim", sim,
            "--connect", endpoint]
    out = open(log, "wb")  # noqa: SIM115 - closed with the process by the OS
    return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                            env=dict(os.environ, RUST_LOG="error"))


def events_of(watcher: Watcher, kind: str, ids: set[int]) -> list[dict]:
    return [e for e in watcher.events if e["type"] == kind and e.get("id") in ids]


def tick(watcher: Watcher) -> int:
    """The latest clock tick, inside a ``wait_for`` predicate (which holds the watcher's lock)."""
    return watcher.clocks[-1]["tick"] if watcher.clocks else -1


def consecutive_after(ticks: list[int], after: int) -> list[int]:
    """The ticks sensed after ``after``, which must each be the one before plus one."""
    later = [t for t in ticks if t > after]
    assert later == list(range(later[0], later[0] + len(later))), later[:20]
    return later
