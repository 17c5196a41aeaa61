"""Compile (or load from numba's disk cache) every router kernel before the router says it is up.

The channel's kernels (line of sight, the keyed draws, interval sums) are compiled on first use;
a cold compile takes seconds, and a router that compiled on its first frame would miss the
first seconds of a lockstep run, which does not wait for it. :func:`warm_up` runs a throwaway
:class:`~shoal.router.core.RouterCore` with the run's own channel, terrain and sound speed over
three agents until their frames are decided (two of them sending at once, so that
interference is summed), so the kernels see the argument types of the real run.
"""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np

from shoal import protocol
from shoal.protocol import keys

WARM_TICKS = 8
MAX_WARM_TICKS = 100_000  # a bound, not a length: the warm frames end within seconds


def _state(tick: int, dt: float, pos: np.ndarray) -> dict[str, Any]:
    return {"tick": tick, "time": tick * dt, "n": pos.shape[0],
            "pos": protocol.pack_array(pos, "<f8"),
            "alive": protocol.pack_array(np.ones(pos.shape[0]), "u1")}


def warm_up(channel: Any, *, seed: int, los: Any, sound: Any, dt: float = 0.01) -> None:
    """Exercise every kernel the router will call, on a copy of its set-up; keeps no state."""
    from shoal.router.core import RouterCore
    from shoal.router.intervals import overlap_sums

    core = RouterCore(channel, seed=seed, los=los, sound=sound)
    x0, y0 = (los.origin if los is not None else (0.0, 0.0))
    pos = np.array([[x0 + 1.0, y0 + 1.0, -1.0], [x0 + 2.0, y0 + 1.0, -1.0],
                    [x0 + 1.5, y0 + 2.0, -1.0]])
    core.on_state(_state(0, dt, pos))
    for frame, medium in enumerate(channel.media or ("acoustic",)):
        for sender in (0, 1):  # overlapping frames at agent 2
            payload = msgpack.packb({"v": 1, "id": sender, "frame": frame, "medium": medium,
                                     "dst": -1, "data": b"warm", "tick": 0})
            core.on_tx(keys.tx("warm", sender), sender, payload)
    tick = 1
    # tick on until every warm frame is decided: the timeline's sums, the decision and the
    # tally kernels run only then, and a frame lasts many ticks (a cold compile there took
    # seconds in the middle of a run, while a lockstep world raced on without the router)
    while tick < WARM_TICKS or (any(s.pending for s in core.schedules.values())
                                and tick < MAX_WARM_TICKS):
        core.on_state(_state(tick, dt, pos))
        tick += 1
    # interference sums run only when receptions overlap in time: compile them directly
    one, two = np.zeros(2, np.int64), np.array([0.0, 0.5])
    overlap_sums(one, two, two + 1.0, np.ones(2), np.arange(2), one[:1], two[:1], two[:1] + 1.0,
                 np.arange(1))
