"""The in-process engine: one lockstep run with no bus, for studies of Python behaviours.

It drives the same pieces the bus connects, in the world process's cycle order
(:mod:`shoal.world.runtime.process`): the world's :class:`~shoal.world.runtime.engine.ModelEngine`
(build, step, sensors and their seeded streams), the agents' behaviours through the same
packed ``sense`` bytes the SDK unpacks and the same packed ``act`` bytes it sends (taken in by
the world's own :class:`~shoal.world.runtime.ingress.ActInbox`: decode, checks, the one
validation gate), the router's :class:`~shoal.router.core.RouterCore` (only when a behaviour
sends messages), and the analyzer's :class:`~shoal.analyzer.core.AnalyzerCore` fed the
encoded ``world/events``, ``eval`` and ``router/links`` payloads and the world's own
``world/state`` message (:meth:`~shoal.analyzer.core.AnalyzerCore.own_state`: the same bytes
a bus analyzer decodes, without the round trip), writing the same run folder
(:class:`~shoal.analyzer.runlog.RunLog`). Per tick ``t``:

1. faults due at ``t`` (``[[faults]] kill`` of agent ids: those bodies are marked dead, as the
   world marks an agent whose token went; router/analyzer kills do not apply here);
2. the alive agents' ``sense`` of ``t``, then ``world/state`` of ``t`` and the events since the
   last state, to the analyzer (state first, as the analyzer receives them) and the router;
3. each agent's delivered messages, then ``act`` (and ``eval`` when due, ``tx``);
4. the actions of ``t`` step the world to ``t + 1``.

What can differ from a bus run under one seed (docs/studies.md): the wall-clock ``cycle.*``
metrics; ``alive.tokens`` around a bus run's start and stop (liveliness races the states);
the tick at which the analyzer hears an ``eval`` report (here always before the next state; on
the bus it races the next state, which moves ``entropy.*`` by a tick now and then); and when a
router delivery reaches a behaviour (here before the next act).
"""

from __future__ import annotations

import time as wallclock
from collections import deque
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from shoal import protocol
from shoal.errors import ScenarioError

_packb = msgpack.packb


class _Agent:
    __slots__ = ("id", "key", "behaviour", "inbox", "sends", "evaluates", "next_eval", "frame")

    def __init__(self, agent_id: int, behaviour: Any, sends: bool, evaluates: bool,
                 hears: bool) -> None:
        self.id = agent_id
        self.key = f"act/{agent_id}"  # the world's intake reads the id from the key's tail
        self.behaviour = behaviour
        self.inbox: deque[Any] | None = deque() if hears else None
        self.sends = sends
        self.evaluates = evaluates
        self.next_eval = 0.0
        self.frame = 0


def _agents(scenario: Any, engine: Any) -> list[_Agent]:
    """Bind every agent's behaviour with the join reply the world would send it."""
    from shoal.agents.behaviour import AgentInfo, overrides
    from shoal.agents.cli import load_behaviour

    agents = []
    for k, group in enumerate(scenario.agents):
        language = getattr(group, "language", "python")
        if group.behaviour is None or language != "python":
            what = "a command" if group.behaviour is None else f"language = {language!r}"
            raise ScenarioError(scenario.where(f"agents[{k}]"), "the in-process engine runs "
                                f"Python behaviours only; this group has {what} (use "
                                "--engine bus)")
        cls = load_behaviour(group.behaviour)
        for i in group.ids:
            info = engine.slot_info(i)
            reply = {"v": 1, "ok": True, "id": i, "kind": group.kind, "sim": scenario.name,
                     "pos": info["pos"], "heading": info["heading"], "dt": engine.dt,
                     "tick": engine.tick, "mode": "lockstep", "sensors": info["sensors"]}
            if info.get("params"):
                reply["params"] = info["params"]
            reply["kind_params"] = info["kind_params"]  # as the world's join reply has them
            reply = protocol.decode("join_reply", protocol.encode("join_reply", reply))
            behaviour = cls()
            behaviour.bind(AgentInfo.from_reply(reply))
            agents.append(_Agent(i, behaviour, overrides(behaviour, "messages"),
                                 overrides(behaviour, "evaluate"),
                                 overrides(behaviour, "on_message")))
    return agents


def _router(scenario: Any, engine: Any) -> Any:
    """The channel model's core over the world's own terrain message (None: no channel)."""
    if not scenario.channel:
        return None
    from shoal.router.config import ChannelConfig
    from shoal.router.core import RouterCore
    from shoal.router.process import line_of_sight_from, sound_speed_for

    channel = ChannelConfig.from_config(scenario.channel, where=scenario.where("channel"))
    los = sound = None
    if channel.model != "ideal":
        terrain = protocol.decode("terrain", protocol.encode("terrain",
                                                             engine.terrain_message()))
        los = line_of_sight_from(terrain, channel.los_step_m, channel.los_engine)
        sound = sound_speed_for(channel, scenario, float(los.heights.min()))
    return RouterCore(channel, seed=engine.seed, los=los, sound=sound)


def _fault_plan(scenario: Any, dt: float) -> dict[int, list[int]]:
    """Agent ids each fault kills, by the tick it happens at (the launcher's rounding)."""
    from shoal.launch.faults import fault_tick

    plan: dict[int, list[int]] = {}
    for fault in scenario.faults:
        ids = [t for t in fault.kill if isinstance(t, int)]
        if ids:
            plan.setdefault(fault_tick(fault.at, dt), []).extend(ids)
    return plan


class InProcessRun:
    """One lockstep run of ``scenario`` in this process, logged to ``run_dir``."""

    def __init__(self, scenario: Any, run_dir: str | Path, *, sim: str | None = None) -> None:
        from shoal.analyzer.context import Setup
        from shoal.analyzer.core import AnalyzerCore
        from shoal.analyzer.metrics import eval_interval
        from shoal.analyzer.runlog import RunLog
        from shoal.world.runtime.engine import ModelEngine

        self.scenario = scenario
        self.engine = ModelEngine(scenario)
        self.sim = sim or scenario.name
        setup = Setup.from_scenario(scenario, sim=self.sim)
        self.analyzer = AnalyzerCore(setup)
        self.agents = _agents(scenario, self.engine)
        self.router = _router(scenario, self.engine) if any(
            a.sends for a in self.agents) else None
        self.eval_every = float(eval_interval(scenario.metrics))
        self.faults = _fault_plan(scenario, self.engine.dt)
        self.max_ticks = scenario.simulation.total_ticks(self.engine.dt)
        self.runlog = RunLog(run_dir, meta={
            "sim": self.sim, "scenario": scenario.label, "agents": setup.n_agents,
            "agent_kinds": list(setup.agent_kinds), "cycle": setup.cycle, "mode": "lockstep",
            "engine": "inprocess"})
        self.dead: set[int] = set()
        self.events: list[dict[str, Any]] = [
            {"type": "join", "id": a.id, "kind": self.engine.slot_kinds[a.id]}
            for a in self.agents]

    def run(self) -> int:
        """Run to the scenario's duration; returns the number of ticks stepped."""
        from shoal.world.runtime.publish import state_message

        e, analyzer = self.engine, self.analyzer
        for a in self.agents:
            analyzer.token(a.id, True)
        inbox = self._inbox()
        unpack = msgpack.unpackb
        try:
            while True:
                self._apply_faults(e.tick)
                alive = e.state_arrays()["alive"]
                live = [a for a in self.agents if a.id not in self.dead and alive[a.id]]
                senses = e.sense_messages([a.id for a in live])
                state = state_message(e.tick, e.time, e.kind_names, e.state_arrays())
                self._to_analyzer(state)
                if self.router is not None:
                    self._route(self.router.on_state(state))
                if e.tick >= self.max_ticks:
                    break
                for agent, data in zip(live, senses, strict=True):
                    self._act(agent, unpack(data), inbox)
                e.step(inbox.take(e.tick + 1))
                self.events.extend(e.step_events())
        finally:
            self.events.append({"type": "stop", "cycles": e.tick, "deadline_misses": 0,
                                "lockstep_timeouts": 0})
            self._events_to_analyzer()
            self.runlog.close()
        return e.tick

    def _inbox(self) -> Any:
        """The world's own act intake (decode, range check, validation gate, latest per agent)."""
        from shoal.world.runtime.ingress import ActInbox, Rejections

        n = self.engine.n_agents
        self.rejections = Rejections(n, lambda agent_id, message: None)
        self.live = np.ones(n, dtype=np.uint8)  # the inbox's live mask: every slot but the dead
        return ActInbox(n, self.rejections, self.live,
                        lambda agent_ids, tick: None)

    def _apply_faults(self, tick: int) -> None:
        ids = [i for i in self.faults.pop(tick, []) if i not in self.dead]
        if not ids:
            return
        self.engine.set_alive(ids, False)
        self.dead.update(ids)
        self.live[ids] = 0
        for i in ids:
            self.events += [{"type": "leave", "id": i},
                            {"type": "death", "id": i, "reason": "token",
                             "detected_tick": tick, "cycles_to_mark": 0}]
            self.analyzer.token(i, False)

    def _to_analyzer(self, state: dict[str, Any]) -> None:
        # the world's own message: no encode/decode/check round trip (the bus analyzer's frame
        # is built from the same bytes, so its metrics are the same)
        result = self.analyzer.own_state(state, wallclock.perf_counter())
        self.runlog.append(result.frame, result.values)
        self._events_to_analyzer()

    def _events_to_analyzer(self) -> None:
        events, self.events = self.events, []
        events.extend(self.rejections.take_events())
        if not events:
            return
        e = self.engine
        got = self.analyzer.events(protocol.encode(
            "events", {"v": 1, "tick": e.tick, "time": e.time, "events": events}))
        if got is not None:
            self.runlog.append_events(*got)

    def _act(self, agent: _Agent, msg: dict[str, Any], inbox: Any) -> None:
        from shoal.agents.behaviour import Reading

        b, tick = agent.behaviour, msg["tick"]
        while agent.inbox:
            b.on_message(agent.inbox.popleft())
        reading = Reading(agent.id, tick, msg["time"], msg["sensors"])
        inbox.receive(agent.key, _packb(b.act(reading).message(agent.id, tick)))
        if agent.sends and self.router is not None:
            self._send(agent, b.messages() or (), tick)
        if agent.evaluates and self.eval_every > 0 and reading.time >= agent.next_eval:
            agent.next_eval = reading.time + self.eval_every
            values = b.evaluate()
            if values:
                from shoal.agents.inbound import plain

                params = {str(k): plain(v) for k, v in values.items()}
                self.analyzer.eval(protocol.encode("eval", {"v": 1, "id": agent.id,
                                                            "tick": tick, "params": params}))

    def _send(self, agent: _Agent, txs: Any, tick: int) -> None:
        from shoal.protocol import keys

        for tx in txs:
            agent.frame += 1
            payload = protocol.encode("tx", {
                "v": 1, "id": agent.id, "frame": agent.frame, "medium": tx.medium,
                "dst": int(tx.dst), "data": bytes(tx.data), "tick": tick})
            self._route(self.router.on_tx(keys.tx(self.sim, agent.id), agent.id, payload))

    def _route(self, out: Any) -> None:
        from shoal.agents.behaviour import Rx

        by_id = {a.id: a for a in self.agents}
        for agent_id, msg in out.rx:
            agent = by_id.get(agent_id)
            if agent is not None and agent.inbox is not None:
                agent.inbox.append(Rx.from_message(msg))
        if out.links is not None:
            self.analyzer.links(protocol.encode("links", out.links))
        if out.events is not None:
            self.events.extend({**ev, "source": "router"} for ev in out.events["events"])
