"""A Supporter that remembers what the world told it: its join reply's suite and its turbidity.

Run by ``shoal agent`` with this folder on PYTHONPATH and ``SHOAL_TEST_SENSE_LOG`` naming a
folder: at exit every hosted agent writes ``{"sensors": [...], "turbidity": {tick: value}}`` to
``<folder>/probe-<id>.json``. It behaves exactly as the Supporter otherwise.
"""

from __future__ import annotations

from probe_log import log_at_exit

from shoal.agents.supporter import Supporter

_HOSTED: list[SensorProbe] = []


class SensorProbe(Supporter):
    def setup(self, info) -> None:
        super().setup(info)
        self.turbidity: dict[int, float | None] = {}
        _HOSTED.append(self)

    def act(self, reading):
        self.turbidity[reading.tick] = reading.sensors.get("turbidity", "absent")
        return super().act(reading)


log_at_exit("probe", _HOSTED, lambda agent: {"sensors": list(agent.info.sensors),
                                             "turbidity": agent.turbidity})
