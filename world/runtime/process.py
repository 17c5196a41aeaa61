"""The world process: ``shoal world SCENARIO`` runs the model as a Zenoh peer.

One :class:`WorldProcess` owns the :class:`~shoal.world.runtime.engine.Engine` (model and state)
and runs the discrete action model. Every cycle, for tick ``t``:

1. apply what happened since the last cycle: joins, deaths (liveliness tokens gone), ``ctl set``;
2. publish ``sense/<id>`` of tick ``t`` to every joined, alive agent, then ``world/state``,
   ``world/clock`` and (if anything happened) one ``world/events`` message;
3. collect actions: *lockstep* waits until every live agent has sent its act for tick ``t`` (or
   died, or ``lockstep_timeout`` passed); *realtime* sleeps until the cycle's wall-clock
   deadline (a cycle whose work overran it is a counted ``deadline_miss``), then takes every
   act that came meanwhile;
4. take the latest valid action per agent (none: no effect) and step to ``t + 1``.

Acts queue in Zenoh until the loop takes them in batches (:mod:`.lockstep`, :mod:`.ingress`);
the rest of the inbound work (joins, deaths, ctl, sense queries) runs on Zenoh's callback
threads (:mod:`.roster`, :mod:`.ctl`, :mod:`.queries`). It stops on SIGINT/SIGTERM,
``ctl stop`` or the scenario's duration, publishes a final clock with ``running = false``,
undeclares and closes the session.
"""

from __future__ import annotations

import logging
import threading
import time as wallclock
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from shoal import protocol
from shoal.bus.iothreads import batch_new_zenoh_threads, batch_zenoh_threads
from shoal.bus.net import undeclare_all
from shoal.heap import freeze_startup_heap
from shoal.protocol import keys
from shoal.signals import on_stop_signals
from shoal.world.runtime import bundles, native
from shoal.world.runtime.clock import LockstepGate, RealtimePacer, SectionTimes
from shoal.world.runtime.ctl import CLOCK_PARAMS, CtlDesk, clock_param_problem
from shoal.world.runtime.engine import ClockSettings, Engine
from shoal.world.runtime.ingress import ActInbox, Rejections
from shoal.world.runtime.lockstep import ActQueue
from shoal.world.runtime.native import NativeActs
from shoal.world.runtime.publish import EventLog, Outbox, state_message
from shoal.world.runtime.queries import QueryDesk
from shoal.world.runtime.roster import Roster

log = logging.getLogger("shoal.world")
LINGER = 0.25  # seconds between the final publish and closing the session


class WorldProcess:
    """The running world: session-side declarations plus the cycle loop."""

    def __init__(self, engine: Engine, settings: ClockSettings, session: zenoh.Session,
                 link: Any = None, *, bundles: bool = True) -> None:
        self.engine = engine
        self.link = link  # the native message loop (shoal.world.runtime.native), or None
        self.settings = settings
        self.session = session
        self.mode = settings.mode
        self.lockstep = settings.mode == "lockstep"
        self.cycle = float(settings.cycle)
        self.lockstep_timeout = float(settings.lockstep_timeout)
        n = engine.n_agents
        self.stop_event = threading.Event()
        self.gate = LockstepGate()
        self.pacer = RealtimePacer(self.cycle)
        self.times = SectionTimes()
        self.roster = Roster(engine.slot_kinds, on_death=self._on_death)
        self.ctl = CtlDesk(self._check_set)
        self.outbox = Outbox(session, settings.sim, n, protocol.encode, link, bundles=bundles)
        self.rejections = Rejections(n, self._send_error)
        self.inbox = ActInbox(n, self.rejections, self.roster.live,
                              self.gate.arrived, apply_late=not self.lockstep,
                              act_prefix=keys.act(settings.sim, 0)[:-1])
        self.events = EventLog()
        self.started = False
        self.started_at = 0.0
        self.stopped_at = 0.0
        self.lockstep_timeouts = 0
        self._rate_t0 = wallclock.perf_counter()
        self._rate_n = 0
        self.cycle_rate = 0.0
        self.last_state: bytes | None = None
        self.queries = QueryDesk(settings.sim, self.mode, engine=engine, roster=self.roster,
                                 rejections=self.rejections, ctl=self.ctl, outbox=self.outbox,
                                 status=self.status, request_stop=self.request_stop)
        self._declared: list[Any] = []
        self.acts: ActQueue | NativeActs | None = None  # the act channel the loop drains
        self.wait_for_go = False  # --wait-go: see wait_go
        self.loop_note = ""  # which message loop runs (native.open_front), printed at start
        self.listening: list[str] = []  # the endpoints peers reach the world at (serve sets them)

    # -- set-up ------------------------------------------------------------------------------
    def declare(self) -> None:
        """Declare the subscribers and queryables (publishers are declared by the Outbox)."""
        s, sim = self.session, self.settings.sim
        # acts queue in Zenoh and the world's own thread takes them in one batch: in lockstep
        # while it waits for them, in realtime once the cycle's sleep is over (a callback per
        # act on Zenoh's thread contended with the cycle for the GIL, at every act)
        if self.link is not None and self.link.takes_acts:
            self.acts = NativeActs(self.link, self.inbox, self.gate, self.stop_event)
        else:
            self.acts = ActQueue(s, sim, self.inbox, self.gate, self.stop_event)
        self._declared = [
            *self.acts.declared,
            s.liveliness().declare_subscriber(keys.alive_wildcard(sim), self.roster.on_liveliness,
                                              history=True),
            s.declare_queryable(keys.join(sim), self.queries.on_join),
            s.declare_queryable(keys.ctl(sim), self.queries.on_ctl),
            s.declare_queryable(keys.terrain(sim), self.queries.on_terrain),
            s.declare_queryable(keys.sense_wildcard(sim), self.queries.on_sense_query),
            # every other role exits when this token goes (shoal.bus.worldwatch): undeclared last,
            # after the final clock and events, or by Zenoh when this process dies or hangs
            s.liveliness().declare_token(keys.world_alive(sim)),
        ]

    def _send_error(self, agent_id: int, message: dict[str, Any]) -> None:
        try:
            self.outbox.error(agent_id, message)
        except Exception as exc:  # noqa: BLE001 - an error reply must never raise into ingress
            log.debug("error reply to %s failed: %s", agent_id, exc)

    # -- ctl helpers -------------------------------------------------------------------------
    def _check_set(self, param: str, value: Any) -> str | None:
        """Why ``ctl set param value`` is refused (None: accepted); a refusal is an event."""
        if param in CLOCK_PARAMS:
            problem = clock_param_problem(value)
        else:
            problem = self.engine.check_param(param, value)
        if problem is not None:
            self.events.add({"type": "set_failed", "param": param[:128], "reason": problem[:300]})
        return problem

    def _apply_sets(self) -> None:
        for param, value in self.ctl.take_sets():
            if param == "cycle":
                self.cycle = float(value)
                self.pacer.set_cycle(self.cycle)
            elif param == "lockstep_timeout":
                self.lockstep_timeout = float(value)
            else:
                try:
                    self.engine.set_param(param, value)
                except Exception as exc:  # noqa: BLE001 - checked already; report, go on
                    self.events.add({"type": "set_failed", "param": param,
                                     "reason": str(exc)[:300]})
                    continue
            self.events.add({"type": "set", "param": param, "value": value})

    def status(self) -> dict[str, Any]:
        """A readable snapshot for ``world/ctl`` replies and logs (safe from any thread)."""
        counts = self.roster.counts()
        return {
            "sim": self.settings.sim,
            "tick": self.engine.tick,
            "time": self.engine.time,
            "dt": self.engine.dt,
            "mode": self.mode,
            "cycle": self.cycle,
            "running": self.started and not self.ctl.paused and not self.stop_event.is_set(),
            "paused": self.ctl.paused,
            "started": self.started,
            "agents": counts["agents"],
            "joined": counts["joined"],
            "alive": counts["alive"],
            "dead": counts["dead"],
            "cycles": self.times.cycles,
            "cycle_rate": round(self.cycle_rate, 3),
            "mean_cycle_rate": round(self.mean_cycle_rate(), 3),
            "cycle_ms": self.times.mean_ms(),
            "act_handling_ms": round(1e3 * self.inbox.busy / max(self.times.cycles, 1), 4),
            "deadline_misses": self.pacer.deadline_misses,
            "late_start_misses": self.pacer.late_starts,
            "worst_cycle_work_ms": round(1e3 * self.pacer.worst_work, 3),
            "lockstep_timeouts": self.lockstep_timeouts,
            "rejected": self.rejections.total,
            "acts_accepted": self.inbox.accepted,
            "senses_sent": self.outbox.senses_sent,
            "sense_bundles": self.outbox.bundles.held(),
            "bundles_sent": self.outbox.bundles_sent,
            "late_acts": self.inbox.late,
            "params": {"cycle": self.cycle, "lockstep_timeout": self.lockstep_timeout,
                       **self.engine.params()},
        }

    def mean_cycle_rate(self) -> float:
        """Cycles per wall-clock second since ticking started (0 before the first cycle)."""
        if not self.started or not self.times.cycles:
            return 0.0
        end = self.stopped_at or wallclock.perf_counter()
        return self.times.cycles / max(end - self.started_at, 1e-9)

    def request_stop(self) -> None:
        """Stop at the next cycle boundary (signal handlers and ``ctl stop`` call this)."""
        self.stop_event.set()
        self.ctl.wake.set()
        self.gate.interrupt()
        if self.acts is not None:
            self.acts.wake()

    def _on_death(self, agent_id: int) -> None:
        """A live agent's token went (liveliness thread): stop waiting for it at once."""
        self.gate.gone(agent_id)
        if self.acts is not None:
            self.acts.wake()

    # -- the loop ----------------------------------------------------------------------------
    def _apply_roster(self) -> None:
        joins, deaths = self.roster.take_changes()
        tick = self.engine.tick
        if joins:
            self.engine.set_alive(joins, True)
            for i in joins:
                self.events.add({"type": "join", "id": i, "kind": self.engine.slot_kinds[i]})
        if deaths:
            self.engine.set_alive([i for i, _ in deaths], False)
            for i, detected in deaths:
                self.events.add({"type": "leave", "id": i})
                self.events.add({"type": "death", "id": i, "reason": "token",
                             "detected_tick": detected, "cycles_to_mark": tick - detected})
            # a slot that died and came back within one cycle: its body follows its token
            self.engine.set_alive([i for i in joins if self.roster.is_live(i)], True)

    def _publish(self) -> None:
        e = self.engine
        tick, time = e.tick, e.time
        arrays = e.state_arrays()
        alive = arrays["alive"]
        live = self.roster.live_array()
        ids = live[np.asarray(alive, dtype=bool)[live]]
        if self.lockstep:
            self.gate.arm(tick, live.tolist())
        mark = self.times.mark
        mark("roster")
        buffer, bounds = e.packed_senses(ids)
        mark("sensors")
        self.outbox.sense_packed(tick, ids, buffer, bounds)
        mark("sense_put")
        self.last_state = self.outbox.state(state_message(tick, time, e.kind_names, arrays))
        self.outbox.clock(tick, time, e.dt, self.mode, True)
        events = self.events.take()
        events.extend(self.rejections.take_events())
        self.outbox.events(tick, time, events)
        mark("state_clock_events")

    def _collect(self) -> None:
        if self.lockstep:
            self.acts.drain(wallclock.perf_counter() + self.lockstep_timeout)
            missing = self.gate.wait(0.0)
            if missing and not self.stop_event.is_set():
                self.lockstep_timeouts += 1
                self.events.add({"type": "lockstep_timeout", "missing": missing[:64],
                             "count": len(missing)})
        else:
            overrun = self.pacer.wait_next(self.stop_event)
            if overrun > 0.0:
                pacer = self.pacer
                self.events.add({"type": "deadline_miss", "cycle_ms": 1e3 * (self.cycle + overrun),
                             "overrun": overrun, "misses": pacer.deadline_misses,
                             "work": pacer.last_work, "late_start": pacer.last_late_start})

    def _wait_paused(self) -> None:
        self.outbox.clock(self.engine.tick, self.engine.time, self.engine.dt, self.mode, False)
        while not self.stop_event.is_set() and not self.ctl.may_run():
            self.ctl.wake.wait(0.05)
            if self.acts is not None:
                self.acts.drain(None)  # keep the queue short; these acts are late or early
        self.pacer.restart()

    def wait_go(self) -> None:
        """A ``--wait-go`` world: answer joins and ctl, but wait for ``ctl start`` (or stop).

        The launcher starts the world first, then the router, analyzer and agents, and says go
        once every one of them is ready: the join timeout and the clock start only then, so a
        slow start-up (a cold kernel cache) cannot eat into them.
        """
        while not (self.ctl.go.is_set() or self.stop_event.is_set()
                   or self.ctl.stop_requested.is_set()):
            self.ctl.go.wait(0.05)

    def run(self) -> int:
        """Wait for joins, then cycle until stopped; always publishes the final clock."""
        try:
            if self.wait_for_go:
                self.wait_go()
            self.roster.wait_all_ready(self.settings.join_timeout, self.stop_event)
            absent = [i for i in range(self.engine.n_agents) if not self.roster.is_live(i)]
            self.engine.set_alive(absent, False)  # a body lives only while its token does
            batch_zenoh_threads()  # the links are up: Zenoh's I/O threads stop preempting
            # the cycle (shoal.bus.iothreads)
            self.started = True
            self.started_at = wallclock.perf_counter()
            self.pacer.restart()
            self.times.start()
            max_ticks = self.settings.max_ticks
            while not self.stop_event.is_set():
                if self.ctl.stop_requested.is_set():
                    break
                self._apply_sets()
                self.roster.release_stale(self.settings.join_timeout)
                self._apply_roster()
                if not self.ctl.may_run():
                    self._wait_paused()  # returns with one cycle granted, or stopping
                    if self.stop_event.is_set() or self.ctl.stop_requested.is_set():
                        break
                    self._apply_sets()
                    self._apply_roster()
                self.roster.tick = self.engine.tick
                self._publish()
                if max_ticks is not None and self.engine.tick >= max_ticks:
                    break
                self._collect()
                self.times.mark("wait_acts" if self.lockstep else "wait_deadline")
                if self.stop_event.is_set():
                    break
                self._apply_roster()  # deaths seen while waiting are applied before the step
                if not self.lockstep:
                    self.acts.drain(None)  # every act that came in time, in one batch
                actions = self.inbox.take(self.engine.tick + 1)
                self.times.mark("take_actions")
                self.engine.step(actions)
                self.times.mark("step")
                self.times.cycles += 1
                self._rate_n += 1
                now = wallclock.perf_counter()
                if now - self._rate_t0 >= 1.0:
                    self.cycle_rate = self._rate_n / (now - self._rate_t0)
                    self._rate_t0, self._rate_n = now, 0
                    batch_new_zenoh_threads()  # threads Zenoh started since (iothreads)
                for event in self.engine.step_events():
                    self.events.add(event)
        finally:
            self._finish()
        return 0

    def _finish(self) -> None:
        e = self.engine
        self.stopped_at = wallclock.perf_counter()
        try:
            events = self.events.take()
            events.extend(self.rejections.take_events())
            events.append({"type": "stop", "cycles": self.times.cycles,
                           "deadline_misses": self.pacer.deadline_misses,
                           "lockstep_timeouts": self.lockstep_timeouts})
            self.outbox.events(e.tick, e.time, events)
            self.outbox.clock(e.tick, e.time, e.dt, self.mode, False)
        except Exception as exc:  # noqa: BLE001 - shutting down anyway
            log.warning("final publish failed: %s", exc)

    def close(self) -> None:
        """Undeclare everything this process declared."""
        undeclare_all(self._declared)
        self._declared = []
        if self.acts is not None:
            self.acts.close()
        self.outbox.close()


def serve(engine: Engine, settings: ClockSettings, config: zenoh.Config,
          on_ready: Callable[[WorldProcess], None] | None = None, *,
          wait_go: bool = False) -> int:
    """Open a session, run the world until it stops, close everything; return the exit code.

    ``wait_go``: tick only after a ``ctl start`` (see :meth:`WorldProcess.wait_go`).
    """
    from shoal.bus import net

    zenoh.init_log_from_env_or("error")
    net.report_bound_ports(config)
    front, loop_note = native.open_front(config, settings.sim, engine.n_agents)
    link = front.link if front is not None else None
    session = native.open_session(config, front)
    world = WorldProcess(engine, settings, session, link, bundles=bundles.allowed(config))
    world.loop_note = loop_note
    world.wait_for_go = wait_go
    try:
        world.listening = (front.endpoints(config) if front is not None
                           else net.bound_endpoints(session, config))
        on_stop_signals(world.request_stop)  # SIGINT, SIGTERM: stop at the cycle's end
        world.declare()
        freeze_startup_heap()
        if on_ready is not None:
            on_ready(world)
        return world.run()
    finally:
        # zenoh has no flush: give the final clock and events time to leave the tx queues
        # before the session (and with it every pending message) goes away
        wallclock.sleep(LINGER)
        world.close()
        session.close()
        if link is not None:  # the front last: the Python session's last messages leave by it
            try:
                link.close()
            except RuntimeError as exc:  # closing anyway
                log.warning("native front close: %s", exc)
