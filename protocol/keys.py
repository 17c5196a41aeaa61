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
from collections.abc import Callable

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


def _documented(build: Callable[..., str], doc: str) -> Callable[..., str]:
    build.__doc__ = doc
    return build


def _one_agent(stream: str) -> Callable[[str, int], str]:
    """The builder of one per-agent stream's key, ``<stream>/<id>``.

    The keys are data (a stream name, a path): one builder each, made here, so that their
    checks are written once and a new key is one line.
    """
    return _documented(lambda sim, agent_id: _agent(sim, stream, agent_id),
                       f"``shoal/<sim>/{stream}/<id>``.")


def _fixed(path: str, doc: str = "") -> Callable[[str], str]:
    """The builder of a key with no agent id, ``shoal/<sim>/<path>``."""
    return _documented(lambda sim: f"{prefix(sim)}/{path}",
                       f"``shoal/<sim>/{path}``" + (f": {doc}" if doc else "."))


def _every_agent(stream: str) -> Callable[[str], str]:
    """The builder of one per-agent stream's wildcard, ``<stream>/*``: every agent's key."""
    assert stream in PER_AGENT, stream
    return _fixed(f"{stream}/*", f"every agent's ``{stream}/<id>``.")


# one builder per stream of PER_AGENT, in its order (``eval_`` leaves the builtin alone)
sense, act, alive, error, tx, rx, eval_ = (_one_agent(s) for s in PER_AGENT)
(sense_wildcard, act_wildcard, alive_wildcard, error_wildcard, tx_wildcard, rx_wildcard,
 eval_wildcard) = (_every_agent(s) for s in PER_AGENT)

act_wake = _fixed("act/wake", (
    "the world's session-local put that ends its own blocked act wait. Not an agent's key "
    "(``wake`` is no id): the act wildcard matches it, so the world's act channel receives it "
    "and the world drops it (``shoal.world.runtime.lockstep``)."))
sense_wake = _fixed("sense/wake", (
    "an agent host's session-local put that ends its own blocked sense wait; as "
    ":func:`act_wake` for the world, the sense wildcard matches it and the host drops it."))

join = _fixed("world/join")
clock = _fixed("world/clock")
state = _fixed("world/state")
events = _fixed("world/events")
world_alive = _fixed("world/alive", (
    "the world's liveliness token; every other role exits when it is gone."))
terrain = _fixed("world/terrain")
ctl = _fixed("world/ctl")
metrics = _fixed("metrics")
links = _fixed("router/links")
router_events = _fixed("router/events")


def senses(sim: str, bundle: str) -> str:
    """``shoal/<sim>/senses/<bundle>``: a host's bundled senses (SPEC §4.16).

    ``bundle`` is the name the host gave in its joins: 1-64 letters, digits, ``_``, ``-``, ``.``.
    """
    problem = bundle_problem(bundle)
    if problem:
        raise ProtocolError(problem)
    return f"{prefix(sim)}/senses/{bundle}"


def bundle_problem(bundle: object) -> str | None:
    """Why ``bundle`` cannot name a host's sense bundle (None: it can).

    The rule of simulation names: one key chunk, no wildcard, no separator.
    """
    if isinstance(bundle, str) and _SIM.match(bundle):
        return None
    shown = repr(bundle)[:80]
    return (f"join_request.bundle: {shown} is not a bundle name (1-64 letters, digits, "
            "'_', '-' or '.')")
router_stats = _fixed("router/stats")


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

