"""A test behaviour for the SDK: thrust is a known function of (tick, id); senses are logged.

Run by ``shoal agent KIND --behaviour known_thrust:KnownThrust`` with this folder on PYTHONPATH
and ``SHOAL_TEST_SENSE_LOG`` naming a folder: at exit every hosted agent writes the ticks of
the senses it received to ``<folder>/agent-<id>.json``.
"""

from __future__ import annotations

from probe_log import log_at_exit

from shoal.agents.behaviour import Action, Behaviour, Reading

_HOSTED: list[KnownThrust] = []


def thrust_for(tick: int, agent_id: int) -> list[float]:
    """The known thrust agent ``agent_id`` sends for ``tick`` (exact in float64)."""
    return [((tick * 7 + agent_id * 3) % 21 - 10) / 10.0, ((tick + agent_id) % 5 - 2) / 4.0,
            ((tick * 3 + agent_id) % 9 - 4) / 8.0]


class KnownThrust(Behaviour):
    """Sends ``thrust_for(tick, id)`` every tick and remembers which ticks it sensed."""

    accepts = ("range", "tolerance", "extra_thrust")  # test scenarios give these; it ignores them

    def setup(self, info) -> None:
        self.ticks: list[int] = []
        _HOSTED.append(self)

    def act(self, reading: Reading) -> Action:
        self.ticks.append(reading.tick)
        return Action(thrust=thrust_for(reading.tick, self.info.id))


log_at_exit("agent", _HOSTED, lambda agent: agent.ticks)
