"""A test behaviour that records the router messages it is handed (``on_message``).

Run by ``shoal agent KIND --behaviour inbox_probe:InboxProbe`` with this folder on PYTHONPATH
and ``SHOAL_TEST_SENSE_LOG`` naming a folder: at exit every hosted agent writes the ``src`` and
``data`` of each message it got to ``<folder>/rx-<id>.json``. ``inbox_probe:Pinger`` also
broadcasts the tick it acts on every 20 ticks (traffic for the router to decide);
``inbox_probe:Staggered`` does so at a tick offset by its id.
"""

from __future__ import annotations

from probe_log import log_at_exit

from shoal.agents.behaviour import Action, Behaviour, Reading, Rx, Tx

_HOSTED: list[InboxProbe] = []


class InboxProbe(Behaviour):
    """Holds still and remembers every delivered message."""

    accepts = ("range", "tolerance", "extra_thrust")  # test scenarios give these; it ignores them

    def setup(self, info) -> None:
        self.received: list[list] = []
        _HOSTED.append(self)

    def act(self, reading: Reading) -> Action:
        return Action()

    def on_message(self, rx: Rx) -> None:
        self.received.append([rx.src, rx.data.decode()])


class Pinger(InboxProbe):
    """An InboxProbe that broadcasts the tick it acts on every :data:`PING_EVERY` ticks."""

    PING_EVERY = 20

    def act(self, reading: Reading) -> Action:
        self.tick = reading.tick
        return Action()

    def messages(self) -> list[Tx]:
        tick = getattr(self, "tick", 0)
        return [Tx(data=str(tick).encode())] if tick % self.PING_EVERY == 0 else []


class Staggered(Pinger):
    """A Pinger whose broadcasts are spread over the period by its id (5 ticks apart), so
    that its neighbours are listening when it talks (an acoustic modem is half-duplex: Pingers
    that all talk on the same ticks hear only the agents that do not ping)."""

    def messages(self) -> list[Tx]:
        tick = getattr(self, "tick", 0) - 5 * self.info.id
        return [Tx(data=str(tick).encode())] if tick % self.PING_EVERY == 0 else []


log_at_exit("rx", _HOSTED, lambda agent: agent.received)
