"""A beacon: an anchored sensor node that keeps its emitter on and reports its battery.

Anchored kinds ignore thrust, so the beacon only switches its signal on (``emit``, default true)
and, in evaluation mode, reports its state of charge (``battery``, fraction 0..1) and its
temperature, pressure and conductance readings when it carries those sensors: what a moored
environmental node with an acoustic pinger does. Vehicles home on its signal (see
:mod:`shoal.agents.tender`).
"""

from __future__ import annotations

from typing import Any

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Reading, param

REPORTED = ("battery", "temperature", "pressure", "conductance")


class Beacon(Behaviour):
    """Emit, measure, report; see the module docstring."""

    accepts = ("emit",)

    def setup(self, info: AgentInfo) -> None:
        self.emit = param(info.params, "emit", True, bool)
        self.last: dict[str, Any] = {}

    def act(self, reading: Reading) -> Action:
        for name in REPORTED:
            value = reading.get(name)
            if value is not None:
                self.last[name] = value
        return Action(emit=self.emit)

    def evaluate(self) -> dict[str, Any]:
        return {"state": "emitting" if self.emit else "silent", **self.last}
