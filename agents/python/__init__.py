"""The Python agent SDK (``shoal.agents``): write a behaviour, run it as agents on the bus.

    from shoal.agents import Action, Behaviour

    class Diver(Behaviour):
        def act(self, reading):
            return Action(thrust=(0.0, 0.0, -0.5))   # body frame: x forward, y left, z up

Run it with ``shoal agent KIND --id N --behaviour mymodule:Diver`` against a running world, or
name it in a scenario's ``[[agents]] behaviour``. The paper's behaviours are
:class:`shoal.agents.explorer.Explorer` and :class:`shoal.agents.supporter.Supporter`;
:class:`~shoal.agents.runner.AgentHost` hosts K agents in one process. docs/runtime.md has the
details.
"""

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Reading, Rx, Tx

__all__ = ["Action", "AgentInfo", "Behaviour", "Reading", "Rx", "Tx"]
