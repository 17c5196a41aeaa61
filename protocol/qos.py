"""Quality-of-service settings that SPEC.md prescribes, as keyword arguments for zenoh.

Per-tick streams (``sense/<id>``, ``act/<id>``, ``world/state``, ``world/clock``) are put through
one declared publisher per key, reliable, with BLOCK congestion control: with the default DROP a
probe lost actions in bursts, with BLOCK none, and a declared publisher's put is cheaper than
``session.put`` (figures in bench/README.md).
"""

from __future__ import annotations

from typing import Any

ENCODING = "application/msgpack"
"""The zenoh encoding string every shoal payload carries."""


def per_tick_publisher_options(*, realtime: bool = False) -> dict[str, Any]:
    """``declare_publisher`` keyword arguments for a per-tick stream.

    Lockstep runs block rather than drop; in realtime the world still uses BLOCK for its own
    per-agent streams (a dropped sense is a lost cycle for that agent) but an agent may pass
    ``realtime=True`` to drop a late action instead of stalling (the world would discard it
    as late anyway).
    """
    import zenoh

    return {
        "encoding": ENCODING,
        "congestion_control": zenoh.CongestionControl.DROP if realtime
        else zenoh.CongestionControl.BLOCK,
        "reliability": zenoh.Reliability.RELIABLE,
    }
