"""An agent host through a partition or a hang: it keeps its slots and takes them back.

protocol/SPEC.md §5.1, "When the world's token goes and comes back". The host keeps its session
and its agents' ``alive/<id>`` tokens while the world is *lost* (it fell silent, then its
token went: the world hangs or the link is cut; :class:`shoal.bus.worldwatch.WorldWatch`).
The world marked the agents dead when their tokens' lease expired on its side; when the link
returns, Zenoh declares the tokens to the world again and the world brings each joined slot
back to life (event ``join``), so the senses resume by themselves. What the host must do:

- take the world's next tick as it is (the clock jumped over the outage):
  :meth:`Rejoin.world_back` runs on Zenoh's receiving thread when the token reappears, before
  the next clock or sense is handed on, and makes the clock follower take the next tick;
- re-join by id a slot that gets no sense for :data:`REJOIN_AFTER` seconds after the world came
  back (a world that no longer counts that slot joined, e.g. one restarted on the same
  endpoints): :meth:`Rejoin.check` sends that slot's ``world/join`` with its id once per
  return. The world answers as to any join by id; the agent's token is already there, so the
  slot is live at once.

A world that stays lost for :data:`shoal.bus.worldwatch.LOST_WINDOW` seconds is gone: the host
stops as it does when the world ends.
"""

from __future__ import annotations

import time as wallclock
from typing import Any

from shoal.agents import joining
from shoal.agents.slot import AgentError, AgentSpec, Slot

REJOIN_AFTER = 2.0
"""Seconds without a sense after the world's return before a slot is joined again by id: the
world revives a slot it kept within one cycle of seeing the token, so a slot still unserved
after two lease periods is one it no longer holds for this agent."""
REJOIN_TIMEOUT = 5.0


class Rejoin:
    """The host's view of the world's outages: notes them and re-joins unserved slots."""

    def __init__(self, host: Any) -> None:
        self.host = host
        self._noted_loss = False
        self._back_at: float | None = None
        self._ticks_at_back: dict[int, int] = {}
        self._pending_note = False

    def world_back(self) -> None:
        """The world's token reappeared (Zenoh's receiving thread): follow its clock afresh."""
        host = self.host
        if host.clock is not None:
            host.clock.forget()
        self._ticks_at_back = {slot.id: slot.last_tick for slot in host.slots}
        self._back_at = wallclock.monotonic()
        self._pending_note = True

    def check(self) -> None:
        """Main-thread part: say what happened, re-join slots the world did not bring back."""
        host, watch = self.host, self.host.watch
        if watch is None:
            return
        if watch.lost() and not self._noted_loss:
            self._noted_loss = True
            host.note(f"the world fell silent and its token went (it hangs or the link is cut); "
                      f"keeping the slots and waiting up to {watch.window:g} s for it")
        if self._pending_note:
            self._pending_note, self._noted_loss = False, False
            host.note("the world is back; following its clock from the next tick")
        back = self._back_at
        if back is None or wallclock.monotonic() - back < REJOIN_AFTER:
            return
        self._back_at = None
        unserved = [slot for slot in host.slots
                    if slot.last_tick == self._ticks_at_back.get(slot.id, slot.last_tick)]
        for slot in unserved:
            self._join_again(slot)

    def _join_again(self, slot: Slot) -> None:
        host = self.host
        spec = AgentSpec(kind=slot.info.kind, behaviour=lambda: slot.behaviour, id=slot.id)
        try:
            replies = joining.join_all(host.session, host.sim, [spec], timeout=REJOIN_TIMEOUT,
                                       stop_event=host.stop_event, orphaned=host.orphaned,
                                       drop=host.drop)
        except AgentError as exc:
            host.note(f"agent {slot.id}: no sense since the world came back, and joining the "
                      f"slot again failed: {exc}")
            return
        if not replies:
            return
        with slot.lock:
            slot.last_tick = -1  # a join: the next sense is taken as the first one
        if host.clock is not None:
            host.clock.forget()
        host.note(f"agent {slot.id}: no sense since the world came back; joined slot "
                  f"{slot.id} again by id (world tick {replies[0]['tick']})")
