"""Key expressions of ``protocol/SPEC.md``: every key lives under ``shoal/<sim>/``.

Per-agent streams put the stream name first and the agent id last (``sense/<id>``, not
``agent/<id>/sense``): zenoh 1.10 matches a message without a cached route against every key
declared under the same parent, so the agent-first layout made a large swarm's cycle many
times slower (figures in bench/README.md).

>>> sense("demo", 3)
'shoal/demo/sense/3'
>>> parse_id("shoal/demo/act/17")
17

:func:`parse_id` is the one parser of agent ids in keys and liveliness tokens for every role
(world, router, analyzer, SDK): ASCII decimal digits without leading zeros, as §3 writes them.
``str.isdigit`` alone also accepts ``"٠"`` (an Arabic-Indic zero) and ``"07"``, which ``int``
reads as 0 and 7: a token ``alive/07`` declared and removed by anyone then "killed" agent 7.
"""

from __future__ import annotations

import re

from shoal.errors import ProtocolError

ROOT = "shoal"
PER_AGENT = ("sense", "act", "alive", "error", "tx", "rx", "eval")
"""Streams with one key per agent, ``<stream>/<id>``."""

_SIM = re.compile(r"^[A-Za-z0-9_\-.]{1,64}$")
_ID = re.compile(r"(?:0|[1-9][0-9]{0,9})", re.ASCII)
MAX_ID = 2**31 - 1


def prefix(sim: str) -> str:
    """``shoal/<sim>``; ``sim`` is 1-64 characters of letters, digits, ``_``, ``-`` or ``.``."""
    if not isinstance(sim, str) or not _SIM.match(sim):
        raise ProtocolError(f"simulation name {sim!r}: expected 1-64 characters of "
                            "letters, digits, '_', '-' or '.'")
    return f"{ROOT}/{sim}"


def _agent(sim: str, stream: str, agent_id: int) -> str:
    if type(agent_id) is not int or agent_id < 0:
        raise ProtocolError(f"{stream} key: agent id must be a non-negative integer, "
                            f"got {agent_id!r}")
    return f"{prefix(sim)}/{stream}/{agent_id}"


def sense(sim: str, agent_id: int) -> str:
    return _agent(sim, "sense", agent_id)


def act(sim: str, agent_id: int) -> str:
    return _agent(sim, "act", agent_id)


def alive(sim: str, agent_id: int) -> str:
    return _agent(sim, "alive", agent_id)


def error(sim: str, agent_id: int) -> str:
    return _agent(sim, "error", agent_id)


def tx(sim: str, agent_id: int) -> str:
    return _agent(sim, "tx", agent_id)


def rx(sim: str, agent_id: int) -> str:
    return _agent(sim, "rx", agent_id)


def eval_(sim: str, agent_id: int) -> str:
    """``eval/<id>`` (named ``eval_`` to leave the builtin alone)."""
    return _agent(sim, "eval", agent_id)


def wildcard(sim: str, stream: str) -> str:
    """``shoal/<sim>/<stream>/*``: every agent's key of one per-agent stream."""
    if stream not in PER_AGENT:
        raise ProtocolError(f"{stream!r} is not a per-agent stream; known: {', '.join(PER_AGENT)}")
    return f"{prefix(sim)}/{stream}/*"


def sense_wildcard(sim: str) -> str:
    return wildcard(sim, "sense")


def act_wildcard(sim: str) -> str:
    return wildcard(sim, "act")


def act_wake(sim: str) -> str:
    """``act/wake``: the world's session-local put that ends its own blocked act wait.

    Not an agent's key (``wake`` is no id): the act wildcard matches it, so the world's act
    channel receives it and the world drops it (``shoal.world.runtime.lockstep``).
    """
    return f"{prefix(sim)}/act/wake"


def sense_wake(sim: str) -> str:
    """``sense/wake``: an agent host's session-local put that ends its own blocked sense wait.

    As :func:`act_wake` for the world: the sense wildcard matches it and the host drops it.
    """
    return f"{prefix(sim)}/sense/wake"


def alive_wildcard(sim: str) -> str:
    return wildcard(sim, "alive")


def error_wildcard(sim: str) -> str:
    return wildcard(sim, "error")


def tx_wildcard(sim: str) -> str:
    return wildcard(sim, "tx")


def rx_wildcard(sim: str) -> str:
    return wildcard(sim, "rx")


def eval_wildcard(sim: str) -> str:
    return wildcard(sim, "eval")


def join(sim: str) -> str:
    return f"{prefix(sim)}/world/join"


def clock(sim: str) -> str:
    return f"{prefix(sim)}/world/clock"


def state(sim: str) -> str:
    return f"{prefix(sim)}/world/state"


def events(sim: str) -> str:
    return f"{prefix(sim)}/world/events"


def world_alive(sim: str) -> str:
    """``world/alive``: the world's liveliness token; every other role exits when it is gone."""
    return f"{prefix(sim)}/world/alive"


def terrain(sim: str) -> str:
    return f"{prefix(sim)}/world/terrain"


def ctl(sim: str) -> str:
    return f"{prefix(sim)}/world/ctl"


def metrics(sim: str) -> str:
    return f"{prefix(sim)}/metrics"


def links(sim: str) -> str:
    return f"{prefix(sim)}/router/links"


def router_events(sim: str) -> str:
    return f"{prefix(sim)}/router/events"


def router_stats(sim: str) -> str:
    return f"{prefix(sim)}/router/stats"


def parse_id(key: object, stream: str | None = None) -> int:
    """The agent id at the end of a per-agent key (``.../act/17`` -> 17).

    With ``stream``, the key's stream must be that one. Raises ProtocolError naming the key.
    """
    text = str(key)
    head, sep, tail = text.rpartition("/")
    if not sep or not tail:
        raise ProtocolError(f"key {text[:200]!r}: expected '<stream>/<id>' at the end")
    if _ID.fullmatch(tail) is None:
        if len(tail) <= 11 and tail.isascii() and tail.isdigit() and tail[0] != "0":
            raise ProtocolError(f"key {text[:200]!r}: agent id {tail} is out of range")
        raise ProtocolError(f"key {text[:200]!r}: agent id {tail[:20]!r} is not a non-negative "
                            "integer in decimal without leading zeros")
    if int(tail) > MAX_ID:
        raise ProtocolError(f"key {text[:200]!r}: agent id {tail} is out of range")
    got = head.rpartition("/")[2]
    if stream is not None and got != stream:
        raise ProtocolError(f"key {text[:200]!r}: expected a {stream}/<id> key")
    if stream is None and got not in PER_AGENT:
        raise ProtocolError(f"key {text[:200]!r}: {got[:40]!r} is not a per-agent stream")
    return int(tail)


def id_or_none(key: object, stream: str | None = None) -> int | None:
    """:func:`parse_id`, with None for a key that carries no valid id (for receive paths)."""
    try:
        return parse_id(key, stream)
    except ProtocolError:
        return None

