"""The world's queryables: ``world/join``, ``world/ctl``, ``world/terrain`` and ``sense/*``.

Each handler runs on a Zenoh thread, always answers (a refusal is ``{ok: false, error}`` or a
``reply_err``), never raises, and records bad requests as ``rejected`` events (no id: the key
carries none). The world process owns the state; :class:`QueryDesk` only reads it (the engine's
slot info, the roster, the latest senses, the status) and hands ``ctl`` commands to the
:class:`~shoal.world.runtime.ctl.CtlDesk`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from shoal import protocol
from shoal.protocol import keys
from shoal.world.runtime.ctl import CtlDesk
from shoal.world.runtime.engine import Engine
from shoal.world.runtime.ingress import Rejections, parse_id
from shoal.world.runtime.publish import ENCODING, Outbox
from shoal.world.runtime.roster import Roster

log = logging.getLogger("shoal.world")
TERRAIN_BURST = 8
TERRAIN_PER_S = 2.0
"""``world/terrain`` replies: at most ``TERRAIN_BURST`` at once, then ``TERRAIN_PER_S`` a second
(a token bucket): a reply is thousands of times the size of its query, so a flood of queries
would queue replies in the world without bound. Each role asks once (retrying every 0.2 s until
the world answers), so the bucket never refuses one of them; a refusal is a ``reply_err``
saying when to retry."""


class TokenBucket:
    """Allows ``burst`` events at once and ``rate`` per second on average (thread-safe)."""

    def __init__(self, burst: int, rate: float) -> None:
        self.burst, self.rate = float(burst), float(rate)
        self._tokens = float(burst)
        self._at = time.monotonic()
        self._lock = threading.Lock()
        self.refused = 0

    def take(self) -> bool:
        with self._lock:
            now = time.monotonic()
            self._tokens = min(self.burst, self._tokens + (now - self._at) * self.rate)
            self._at = now
            if self._tokens >= 1.0:
                self._tokens -= 1.0
                return True
            self.refused += 1
            return False


class QueryDesk:
    """Handlers for the world's queryables, given the parts of the world each one reads.

    ``status`` is the world's readable snapshot (a ``ctl_reply``'s ``status``) and
    ``request_stop`` stops it at the next cycle boundary (an accepted ``ctl stop``).
    """

    def __init__(self, sim: str, mode: str, *, engine: Engine, roster: Roster,
                 rejections: Rejections, ctl: CtlDesk, outbox: Outbox,
                 status: Callable[[], dict[str, Any]],
                 request_stop: Callable[[], None]) -> None:
        self.sim, self.mode = sim, mode
        self.engine, self.roster, self.rejections = engine, roster, rejections
        self.ctl, self.outbox = ctl, outbox
        self.status, self.request_stop = status, request_stop
        self.terrain_bytes: bytes | None = None
        self.terrain_bucket = TokenBucket(TERRAIN_BURST, TERRAIN_PER_S)

    def on_join(self, query: zenoh.Query) -> None:
        """Reserve a slot for the asking agent and reply with its pose and the world's clock."""
        try:
            reply = self.join_reply(query.payload)
        except Exception as exc:  # noqa: BLE001 - the world must answer and keep going
            reply = {"v": 1, "ok": False, "error": f"join: {exc}"[:1000]}
        try:
            query.reply(query.key_expr, protocol.encode("join_reply", reply), encoding=ENCODING)
        except Exception as exc:  # noqa: BLE001
            log.warning("join reply failed: %s", exc)

    def join_reply(self, payload: zenoh.ZBytes | None) -> dict[str, Any]:
        """The ``join_reply`` for one request payload (refusals name the reason)."""
        key = keys.join(self.sim)
        if payload is None:
            self.rejections.reject(key, "join: empty request (expected {v, kind, id?})", None)
            return {"v": 1, "ok": False, "error": "join: empty request (expected {v, kind, id?})"}
        try:
            request = protocol.decode("join_request", payload.to_bytes())
        except protocol.ProtocolError as exc:
            self.rejections.reject(key, str(exc), None)
            return {"v": 1, "ok": False, "error": _join_error(payload.to_bytes(), str(exc))}
        bundle = request.get("bundle")
        if bundle is not None and (problem := keys.bundle_problem(bundle)):
            self.rejections.reject(key, problem, None)
            return {"v": 1, "ok": False, "error": problem}
        result = self.roster.join(request["kind"], request.get("id"))
        if result.id is None:
            self.rejections.reject(key, result.error or "join refused", None)
            return {"v": 1, "ok": False, "error": result.error}
        info = self.engine.slot_info(result.id)
        reply = {
            "v": 1, "ok": True, "id": result.id, "kind": request["kind"],
            "sim": self.sim, "pos": info["pos"], "heading": info["heading"],
            "dt": self.engine.dt, "tick": self.engine.tick, "mode": self.mode,
            "sensors": info["sensors"],
        }
        if info.get("params"):
            reply["params"] = info["params"]
        reply["kind_params"] = info["kind_params"]
        granted = self.outbox.bundles.assign(result.id, bundle)  # None takes a bundle back
        if granted is not None:
            reply["bundle"] = granted
        return reply

    def on_ctl(self, query: zenoh.Query) -> None:
        """Apply one ``ctl_request`` and reply with the status."""
        try:
            payload = query.payload
            if payload is None:
                ok, error = False, "ctl: empty request (expected {v, cmd, ...})"
            else:
                try:
                    request = protocol.decode("ctl_request", payload.to_bytes())
                except protocol.ProtocolError as exc:
                    ok, error = False, str(exc)
                else:
                    ok, error = self.ctl.handle(request)
            if not ok:
                self.rejections.reject(str(query.key_expr), error or "ctl refused", None)
            if ok and self.ctl.stop_requested.is_set():
                self.request_stop()
            reply = {"v": 1, "ok": ok, "status": self.status()}
            if error:
                reply["error"] = error[:1000]
            data = protocol.encode("ctl_reply", reply)
        except Exception as exc:  # noqa: BLE001
            data = protocol.encode("ctl_reply", {"v": 1, "ok": False,
                                                 "error": f"ctl: {exc}"[:1000]})
        try:
            query.reply(query.key_expr, data, encoding=ENCODING)
        except Exception as exc:  # noqa: BLE001
            log.warning("ctl reply failed: %s", exc)

    def on_terrain(self, query: zenoh.Query) -> None:
        """Reply with the heightfield (encoded once, on the first query), rate limited."""
        try:
            if not self.terrain_bucket.take():
                reason = (f"world/terrain: more than {TERRAIN_BURST} queries at once or "
                          f"{TERRAIN_PER_S:g} a second; retry in {1 / TERRAIN_PER_S:g} s")
                self.rejections.reject(str(query.key_expr), reason, None)
                query.reply_err(reason.encode())
                return
            if self.terrain_bytes is None:
                self.terrain_bytes = protocol.encode("terrain", self.engine.terrain_message())
            query.reply(query.key_expr, self.terrain_bytes, encoding=ENCODING)
        except Exception as exc:  # noqa: BLE001
            log.warning("terrain reply failed: %s", exc)

    def on_sense_query(self, query: zenoh.Query) -> None:
        """Answer ``sense/<id>`` (or ``sense/*``) with the latest sense published."""
        try:
            key = str(query.key_expr)
            latest = self.outbox.latest_sense
            if key.endswith("/*") or key.endswith("/**"):
                for i, data in enumerate(latest):
                    if data is not None:
                        query.reply(keys.sense(self.sim, i), data, encoding=ENCODING)
                return
            agent_id = parse_id(key)
            if agent_id is None or agent_id >= self.engine.n_agents:
                reason = f"sense query: no agent {key.rpartition('/')[2][:20]!r}"
                self.rejections.reject(key, reason, None)
                query.reply_err(reason.encode())
                return
            data = latest[agent_id]
            if data is None:
                query.reply_err(f"sense query: no sense published yet for agent {agent_id}"
                                .encode())
                return
            query.reply(query.key_expr, data, encoding=ENCODING)
        except Exception as exc:  # noqa: BLE001
            log.warning("sense query failed: %s", exc)


def _join_error(data: bytes, reason: str) -> str:
    """The reply's ``error``: SPEC §2's exact text for a foreign version, else the reason.

    (The ``rejected`` event keeps the reason with its field path, ``join_request.v: ...``.)
    """
    try:
        v = protocol.codec.unpack("join_request", data, protocol.SPECS["join_request"].max_size)
        v = v.get("v")
    except protocol.ProtocolError:
        v = None
    if type(v) is int and v != protocol.VERSION:
        return f"unsupported protocol version {v} (this side speaks {protocol.VERSION})"
    return reason[:1000]
