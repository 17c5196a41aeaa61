"""Who is in the simulation: join slots and liveliness tokens.

Each scenario agent slot ``i`` (0..N-1, scenario order) has a kind. An agent joins by querying
``world/join`` (:meth:`Roster.join`), which reserves a free slot of its kind (or the slot it
asked for), then declares its liveliness token ``alive/<id>``. An agent is *live* while it has
joined, holds its token and has not died; only live agents get senses, only their acts count,
and the lockstep gate waits only for them. **A body is alive only while its slot is live**: a
join only reserves the slot, and the body comes (back) to life when the token appears (the
``join`` event says so); a reservation whose token does not appear within the join timeout is
released (:meth:`Roster.release_stale`) and leaves the body as it was (dead, for a slot that
died or was never taken). When a live agent's token disappears (its process ended or was
killed) the agent is dead: :meth:`Roster.take_changes` hands the world the joins and deaths to
apply at the next cycle boundary, and ``on_death`` is called at once (on the Zenoh thread) so a
lockstep wait ends without waiting for the timeout. A dead agent's body drifts on; its slot may
be joined again by asking for that id (protocol/SPEC.md §5.1).

Token keys are parsed by the protocol's one parser (:func:`shoal.protocol.keys.parse_id`):
``alive/07`` or ``alive/٠`` name no agent.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from shoal.protocol import keys


@dataclass(frozen=True)
class JoinResult:
    """The outcome of one join request: a slot id, or an error."""

    id: int | None
    error: str | None = None


class Roster:
    """Slots, joins and tokens; every method is thread-safe."""

    def __init__(self, slot_kinds: Sequence[str], on_death: Callable[[int], None]) -> None:
        self.slot_kinds = tuple(slot_kinds)
        self.n = len(self.slot_kinds)
        self._on_death = on_death
        self._lock = threading.Lock()
        self.joined = [False] * self.n
        self.token = [False] * self.n
        self.dead = [False] * self.n
        self.live = np.zeros(self.n, dtype=np.uint8)
        """1 where the slot is live (joined, holding its token, not dead): the act intake reads
        it for every act, so it is kept as a mask beside the three lists it follows from."""
        self._new_joins: list[int] = []
        self._new_deaths: list[tuple[int, int]] = []  # (id, tick at which the token went)
        self._all_ready = threading.Event()
        self._ready = bytearray(self.n)  # 1: joined and (holding its token or dead)
        self._pending = self.n  # slots not ready: counted, not scanned, at every join and token
        self._reserved: dict[int, float] = {}  # slot -> monotonic time of a join without token
        self.tick = 0  # the world's current tick, for stamping detections
        if self.n == 0:
            self._all_ready.set()

    # -- joins (world/join queryable thread) ---------------------------------------------
    def join(self, kind: str, wanted: int | None) -> JoinResult:
        """Give ``kind`` slot ``wanted`` (of that kind, held by no live agent), else a free one."""
        with self._lock:
            if wanted is not None:
                if not 0 <= wanted < self.n:
                    return JoinResult(None, f"join: no slot {wanted} (ids are 0..{self.n - 1})")
                if self.slot_kinds[wanted] != kind:
                    have = self.slot_kinds[wanted]
                    return JoinResult(None, f"join: slot {wanted} is a {have!r}, not a {kind!r}")
                if self.live[wanted]:
                    return JoinResult(None, f"join: slot {wanted} is taken")
                # a slot reserved without a token is answered again: a join reply lost with its
                # link (a loaded machine's start-up) is retried, and the retry is the same join
                slot = wanted
            else:
                kinds, joined = self.slot_kinds, self.joined
                free = [i for i in range(self.n) if kinds[i] == kind and not joined[i]]
                if not free:  # then a dead agent's slot (SPEC §5.1: later joiners take free slots)
                    free = [i for i in range(self.n) if kinds[i] == kind and self.dead[i]
                            and not self.token[i] and i not in self._reserved]
                if not free:
                    if kind not in self.slot_kinds:
                        kinds = sorted(set(self.slot_kinds))
                        return JoinResult(None, f"join: this scenario has no kind {kind!r:.40} "
                                          f"(kinds: {kinds})")
                    return JoinResult(None, f"join: every {kind!r} slot is taken")
                slot = free[0]
            self.joined[slot] = True
            if self.token[slot]:
                self._come_alive(slot)  # the token was there before the join reply arrived
            else:
                self._reserved[slot] = time.monotonic()
            self._update_live(slot)
            self._check_ready(slot)
            return JoinResult(slot)

    def _update_live(self, slot: int) -> None:
        """Bring ``live[slot]`` in line with the slot's lists (lock held)."""
        self.live[slot] = self.joined[slot] and self.token[slot] and not self.dead[slot]

    def _come_alive(self, slot: int) -> None:
        """A joined slot's token is present: the agent (and its body) is live (lock held)."""
        self._reserved.pop(slot, None)
        self.dead[slot] = False
        self._new_joins.append(slot)

    # -- liveliness (subscriber thread) --------------------------------------------------
    def token_put(self, agent_id: int) -> None:
        with self._lock:
            if 0 <= agent_id < self.n and not self.token[agent_id]:
                self.token[agent_id] = True
                if self.joined[agent_id]:
                    self._come_alive(agent_id)
                self._update_live(agent_id)
                self._check_ready(agent_id)

    def token_gone(self, agent_id: int) -> None:
        with self._lock:
            if not 0 <= agent_id < self.n or not self.token[agent_id]:
                return
            self.token[agent_id] = False
            self._update_live(agent_id)
            if not self.joined[agent_id] or self.dead[agent_id]:
                return
            self.dead[agent_id] = True
            self._new_deaths.append((agent_id, self.tick))
        self._on_death(agent_id)

    def on_liveliness(self, sample) -> None:
        """Liveliness subscriber callback for ``alive/*`` (PUT: token appeared, DELETE: gone)."""
        try:
            agent_id = keys.id_or_none(sample.key_expr, "alive")
            if agent_id is None:
                return
            if str(sample.kind).upper().endswith("PUT"):
                self.token_put(agent_id)
            else:
                self.token_gone(agent_id)
        except Exception:  # noqa: BLE001, S110 - a bad token key must never break the world
            return

    # -- the world's thread ----------------------------------------------------------------
    def _check_ready(self, slot: int) -> None:
        """Count ``slot`` ready once it has joined and shown its token (lock held).

        A count, not a scan of every slot: at 10,000 agents a scan at each of the 20,000 joins
        and tokens was the world's largest work while the swarm joined.
        """
        if not self._ready[slot] and self.joined[slot] and (self.token[slot] or self.dead[slot]):
            self._ready[slot] = 1
            self._pending -= 1
            if self._pending == 0:
                self._all_ready.set()

    def wait_all_ready(self, timeout: float, stop: threading.Event) -> bool:
        """Wait until every slot has joined and shown its token (or ``stop``, or the timeout)."""
        step = 0.05
        waited = 0.0
        while waited < timeout and not stop.is_set():
            if self._all_ready.wait(min(step, timeout - waited)):
                return True
            waited += step
        return self._all_ready.is_set()

    def release_stale(self, timeout: float) -> list[int]:
        """Free reserved slots whose token has not appeared within ``timeout`` seconds."""
        if not self._reserved:
            return []
        now = time.monotonic()
        with self._lock:
            stale = [i for i, t0 in self._reserved.items() if now - t0 > timeout]
            for i in stale:
                del self._reserved[i]
                if not self.token[i]:
                    self.joined[i] = False
                    self._pending += self._ready[i]
                    self._ready[i] = 0
                self._update_live(i)
        return stale

    def take_changes(self) -> tuple[list[int], list[tuple[int, int]]]:
        """Joins and (death, detection tick) pairs since the last call."""
        with self._lock:
            joins, self._new_joins = self._new_joins, []
            deaths, self._new_deaths = self._new_deaths, []
        return joins, deaths

    def is_live(self, agent_id: int) -> bool:
        return bool(self.live[agent_id])

    def live_ids(self) -> list[int]:
        """Joined agents that hold a token and have not died (the lockstep gate waits for them)."""
        return self.live_array().tolist()

    def live_array(self) -> np.ndarray:
        """:meth:`live_ids` as an int64 array (the cycle's form: one conversion, not per id)."""
        with self._lock:
            return np.flatnonzero(self.live)

    def counts(self) -> dict[str, int]:
        with self._lock:
            return {
                "agents": self.n,
                "joined": sum(self.joined),
                "alive": int(np.count_nonzero(self.live)),
                "dead": sum(self.dead),
            }
