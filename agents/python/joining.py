"""The join handshake of an agent host, and the ``world/ctl`` status it may ask for.

:func:`join_all` sends every agent's ``join_request`` at once and retries every
:data:`JOIN_RETRY` seconds (a get with no queryable returns at once) until each has a reply or
the timeout passes. Each get waits for its reply until then (:data:`JOIN_QUERY_TIMEOUT` at
least): a world answering 1000 joins on a loaded machine takes seconds (a retry of a join the
world did take, its reply lost, is answered again: the slot has no token yet). While no world
is reachable (every get of a round came back at once, empty) the next round's gets wait only
:data:`JOIN_QUERY_TIMEOUT`: Zenoh keeps a timer task per get for its whole timeout, even after
the get ended, so a host retrying for minutes grew by one per agent and retry. Any peer may
answer a query, so a reply is believed only if it decodes and names the slot, kind and
simulation asked for (:func:`check_join_reply`); any other is dropped and counted, and the
world's own answer waited for; a join that only had such answers says so when it gives up. A
refusal by the world is an :class:`~shoal.agents.slot.AgentError` naming the agent and the
world's reason.
"""

from __future__ import annotations

import threading
import time as wallclock
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from shoal.agents.slot import AgentError, AgentSpec
from shoal.errors import ShoalError
from shoal.protocol import decode, encode, keys

JOIN_RETRY = 0.2
JOIN_QUERY_TIMEOUT = 2.0


def join_all(session: zenoh.Session, sim: str, specs: Sequence[AgentSpec], *, timeout: float,
             stop_event: threading.Event, orphaned: Callable[[], bool],
             drop: Callable[[str, str], None]) -> list[dict[str, Any]] | None:
    """The join reply of each of ``specs``, in order (None: asked to stop before all joined)."""
    key = keys.join(sim)
    pending = dict(enumerate(specs))
    replies: dict[int, dict[str, Any]] = {}
    deadline = wallclock.monotonic() + timeout
    refused = _Refusals(drop)
    no_world = False  # the last round came back at once with nothing
    while pending:
        handlers = {}
        start = wallclock.monotonic()
        wait = JOIN_QUERY_TIMEOUT if no_world else max(JOIN_QUERY_TIMEOUT, deadline - start)
        for index, spec in pending.items():
            request: dict[str, Any] = {"v": 1, "kind": spec.kind, "lang": "python"}
            if spec.id is not None:
                request["id"] = spec.id
            handlers[index] = session.get(key, payload=encode("join_request", request),
                                          timeout=wait)
        heard = False
        for index, handler in handlers.items():
            reply, answered = _first_reply(handler, specs[index], sim, refused.drop)
            heard |= answered
            if reply is not None:
                replies[index] = reply
        no_world = not heard and wallclock.monotonic() - start < JOIN_QUERY_TIMEOUT / 2
        pending = {i: s for i, s in pending.items() if i not in replies}
        if not pending:
            break
        if stop_event.is_set() or orphaned():
            return None
        if wallclock.monotonic() >= deadline:
            within = (f"on {key} within {timeout:g} s ({len(pending)} of {len(specs)} agents "
                      "not joined)")
            if refused.count:
                raise AgentError(f"no valid join reply {within}: {refused.count} replies were "
                                 "refused as not the answer to these joins, the last: "
                                 f"{refused.last}")
            raise AgentError(f"no world answered {within}; is `shoal world` running with the "
                             "same --sim and endpoints?")
        stop_event.wait(JOIN_RETRY)
    return [replies[index] for index in range(len(specs))]


class _Refusals:
    """Join replies dropped by the checks: counted (and passed on) for the join's own error."""

    def __init__(self, drop: Callable[[str, str], None]) -> None:
        self._drop = drop
        self.count = 0
        self.last = ""

    def drop(self, stream: str, reason: str) -> None:
        self.count += 1
        self.last = reason[:300]
        self._drop(stream, reason)


def _first_reply(handler: Any, spec: AgentSpec, sim: str,
                 drop: Callable[[str, str], None]) -> tuple[dict[str, Any] | None, bool]:
    """The first believable reply to one join query (None: none came), and whether any came.

    A timeout counts as an answer (a world was reached, or the wait was long); a refusal raises.
    """
    heard = False
    for reply in handler:
        heard = True
        if reply.ok is None:
            continue
        try:
            data = check_join_reply(spec, sim, reply.ok.payload.to_bytes())
        except ShoalError as exc:
            drop("join_reply", str(exc))
            continue
        if not data["ok"]:
            who = f"agent {spec.id}" if spec.id is not None else "an agent"
            raise AgentError(f"{who} of kind {spec.kind!r}: the world refused the "
                             f"join: {data.get('error', 'no reason given')}")
        return data, True
    return None, heard


def check_join_reply(spec: AgentSpec, sim: str, data: bytes) -> dict[str, Any]:
    """The decoded join reply for ``spec``; ShoalError if it is not an answer to its request."""
    reply = decode("join_reply", data)
    if reply["ok"]:
        if spec.id is not None and reply["id"] != spec.id:
            raise AgentError(f"join_reply.id: {reply['id']} is not the slot asked for, "
                             f"{spec.id}")
        if reply["kind"] != spec.kind:
            raise AgentError(f"join_reply.kind: {reply['kind']!r:.70} is not the kind "
                             f"asked for, {spec.kind!r}")
        if reply["sim"] != sim:
            raise AgentError(f"join_reply.sim: {reply['sim']!r:.70} is not {sim!r}")
    return reply


def world_status(session: zenoh.Session, sim: str) -> dict[str, Any] | None:
    """The world's ``world/ctl`` status (None: no world answered).

    A reply that does not decode gives an empty status (someone answered, saying nothing).
    """
    payload = encode("ctl_request", {"v": 1, "cmd": "status"})
    for reply in session.get(keys.ctl(sim), payload=payload, timeout=1.0):
        if reply.ok is None:
            continue
        try:
            return decode("ctl_reply", reply.ok.payload.to_bytes()).get("status") or {}
        except ShoalError:
            return {}
    return None


def world_stopped(session: zenoh.Session, sim: str) -> bool:
    """True when ``world/ctl`` gives no status, or one saying the world has stopped."""
    status = world_status(session, sim)
    if status is None:
        return True
    return bool(status.get("started") and not status.get("running") and not status.get("paused"))
