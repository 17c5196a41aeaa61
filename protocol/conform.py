"""``shoal conform``: check a running agent of any language against protocol/SPEC.md.

The checker is a minimal world for one agent: it answers ``world/join``, watches
``alive/<id>``, publishes ``sense/<id>`` for a few ticks (with every sensor of the suite, an
unknown top-level key and an unknown sensor key that the agent must ignore), and checks every
``act/<id>`` it receives: it decodes per SPEC, arrives on the assigned id's key, carries that id
and the tick of the sense it answers, once per tick. Midway it sends an ``error/<id>`` message,
which the agent must survive. Like the world it declares the ``world/alive`` token and puts
``world/clock`` after each tick's senses, and it answers an agent that commands its sonar
(act ``sonar_ping``) as the world does: a sonar reading only on the sense after a ping.
With ``--hostile``, at a third of the run it puts the
hostile messages of :func:`~shoal.protocol.conform_checks.hostile_messages` (forged ticks, a
forged clock and ``stop`` event, malformed payloads) just before that tick's real sense: the
agent must drop them all and go on answering every real tick (protocol/SPEC.md §6.1). It
prints one line per check and exits 0 when none failed.

    shoal conform --sim demo --ticks 20        # listens where the world of "demo" would
    shoal agent supporter --sim demo           # (another shell) the agent under test

The network flags are those of every shoal command (``shoal.bus.net``); like the world, the checker
listens on the simulation's loopback hub endpoint unless given ``--listen``/``--connect``.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import threading
import time
from typing import Any

import msgpack

from shoal.errors import ProtocolError, ShoalError
from shoal.protocol import keys
from shoal.protocol.codec import decode, decode_act, encode
from shoal.protocol.conform_checks import (
    SENSOR_SUITE,
    ActLog,
    Report,
    SideLog,
    builtin_sensors,
    hostile_messages,
    synthetic_sensors,
)
from shoal.protocol.qos import ENCODING
from shoal.protocol.schema import VERSION

SONAR_PARAMS: dict[str, Any] = {"sonar_max_range": 50.0, "sonar_ping_energy": 1.0,
                                "sonar_steer_max": [90.0, 45.0]}
"""The sonar's kind parameters in the checker's join reply (the defaults, docs/sensors.md):
``sonar_max_range`` is the "no reading" value of the example sonar readings."""


class MinimalWorld:
    """One agent's world: join, token, sense/act for ``ticks`` ticks, then a report."""

    def __init__(self, session: Any, sim: str, *, ticks: int = 10, timeout: float = 10.0,
                 tick_timeout: float = 2.0, agent_id: int | None = None, dt: float = 0.01,
                 sensors: tuple[str, ...] = SENSOR_SUITE, hostile: bool = False,
                 descriptions: dict[str, Any] | None = None,
                 suites: dict[str, tuple[str, ...]] | None = None) -> None:
        """A world for one agent; a scenario's sensors and suites when given.

        ``descriptions``: the sensors by name (default the built-ins); ``suites``: each kind's
        suite (a scenario's), which then decides the join reply's ``sensors``.
        """
        import zenoh

        self.zenoh = zenoh
        self.session = session
        self.sim = sim
        self.ticks = ticks
        self.timeout = timeout
        self.tick_timeout = tick_timeout
        self.default_id = agent_id
        self.dt = dt
        self.sensors = tuple(sensors)
        self.descriptions = builtin_sensors() if descriptions is None else descriptions
        self.suites = suites
        self.hostile = hostile
        self.report = Report()
        self.joins: queue.Queue[tuple[bytes | None, dict[str, Any] | None, str | None]] = (
            queue.Queue())
        self.acts: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self.side: queue.Queue[tuple[str, str, bytes]] = queue.Queue()
        self.alive: set[int] = set()
        self.alive_changed = threading.Condition()
        self.assigned: int | None = None
        self.latest_sense: bytes | None = None

    # -- callbacks (zenoh threads) ----------------------------------------------------------
    def _on_join(self, query: Any) -> None:
        payload = query.payload.to_bytes() if query.payload is not None else None
        try:
            request = decode("join_request", payload if payload is not None else b"")
            problem = None
        except ProtocolError as exc:
            request, problem = None, str(exc)
        if request is not None and self.suites is not None and request["kind"] not in self.suites:
            problem = (f"unknown kind {request['kind']!r}; the scenario has "
                       f"{', '.join(self.suites)}")
            request = None
        if request is None or self.assigned is not None:
            reason = problem or "the conformance checker serves one agent"
            reply = {"v": VERSION, "ok": False, "error": reason}
        else:
            agent_id = request.get("id", self.default_id if self.default_id is not None else 0)
            self.assigned = agent_id
            if self.suites is not None:
                self.sensors = self.suites[request["kind"]]
            reply = {"v": VERSION, "ok": True, "id": agent_id, "kind": request["kind"],
                     "sim": self.sim, "pos": [10.0, 20.0, -15.0], "heading": 0.5, "dt": self.dt,
                     "tick": 0, "mode": "lockstep", "sensors": list(self.sensors),
                     "params": {"range": 10.0, "tolerance": 1.0}, "kind_params": SONAR_PARAMS
                     if "sonar" in self.sensors else {}}
        query.reply(query.key_expr, encode("join_reply", reply), encoding=ENCODING)
        self.joins.put((payload, request, problem))

    def _on_alive(self, sample: Any) -> None:
        try:
            agent_id = keys.parse_id(str(sample.key_expr), "alive")
        except ProtocolError:
            return
        with self.alive_changed:
            if sample.kind == self.zenoh.SampleKind.PUT:
                self.alive.add(agent_id)
            else:
                self.alive.discard(agent_id)
            self.alive_changed.notify_all()

    def _on_act(self, sample: Any) -> None:
        self.acts.put((str(sample.key_expr), sample.payload.to_bytes()))

    def _on_side(self, stream: str) -> Any:
        def callback(sample: Any) -> None:
            self.side.put((stream, str(sample.key_expr), sample.payload.to_bytes()))

        return callback

    def _on_sense_query(self, query: Any) -> None:
        if self.latest_sense is not None:
            query.reply(query.key_expr, self.latest_sense, encoding=ENCODING)

    # -- the run ------------------------------------------------------------------------------
    def run(self) -> Report:
        s = self.session
        declared = [
            s.declare_queryable(keys.join(self.sim), self._on_join),
            s.liveliness().declare_subscriber(keys.alive_wildcard(self.sim), self._on_alive,
                                              history=True),
            s.declare_subscriber(keys.act_wildcard(self.sim), self._on_act),
            s.declare_subscriber(keys.eval_wildcard(self.sim), self._on_side("eval")),
            s.declare_subscriber(keys.tx_wildcard(self.sim), self._on_side("tx")),
            s.liveliness().declare_token(keys.world_alive(self.sim)),
        ]
        try:
            self._run()
        finally:
            for d in declared:
                d.undeclare()
        return self.report

    def _run(self) -> None:
        r = self.report
        try:
            payload, request, problem = self.joins.get(timeout=self.timeout)
        except queue.Empty:
            r.fail("join: a world/join query arrives", f"none within {self.timeout} s")
            r.skip_rest("no join")
            return
        r.ok("join: a world/join query arrives")
        if request is None:
            r.fail("join: the request decodes per SPEC (join_request)", problem or "")
            r.skip_rest("join refused")
            return
        r.ok("join: the request decodes per SPEC (join_request)",
             f"kind {request['kind']!r}" + (f", id {request['id']}" if "id" in request else "")
             + f"; the reply lists the sensors {', '.join(self.sensors) or '(none)'}")
        agent_id = self.assigned
        assert agent_id is not None
        if not self._wait_alive(agent_id, True):
            r.fail(f"token: alive/{agent_id} is declared after the join",
                   f"not within {self.timeout} s")
            r.skip_rest("no token")
            return
        r.ok(f"token: alive/{agent_id} is declared after the join")
        self._exchange(agent_id)

    def _wait_alive(self, agent_id: int, present: bool) -> bool:
        deadline = time.monotonic() + self.timeout
        with self.alive_changed:
            while (agent_id in self.alive) != present:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self.alive_changed.wait(left)
        return True

    def _exchange(self, agent_id: int) -> None:
        zenoh = self.zenoh
        s = self.session
        pub = s.declare_publisher(keys.sense(self.sim, agent_id), encoding=ENCODING,
                                  congestion_control=zenoh.CongestionControl.BLOCK,
                                  reliability=zenoh.Reliability.RELIABLE)
        sense_q = s.declare_queryable(keys.sense(self.sim, agent_id), self._on_sense_query)
        log = ActLog(agent_id)
        self._drain(log, None)
        hostile_at = self.ticks // 3 if self.hostile and self.ticks >= 3 else None
        try:
            for tick in range(self.ticks):
                msg = self._sense(agent_id, tick, log)
                self.latest_sense = msgpack.packb(msg, use_bin_type=True)
                decode("sense", self.latest_sense)  # the checker's own output must conform
                if tick == hostile_at:
                    for key, payload in hostile_messages(self.sim, agent_id, tick,
                                                         msg["sensors"]):
                        s.put(key, payload, encoding=ENCODING)
                pub.put(self.latest_sense)
                s.put(keys.clock(self.sim), encode("clock", {
                    "tick": tick, "time": tick * self.dt, "dt": self.dt, "mode": "lockstep",
                    "running": True}), encoding=ENCODING)
                if tick == self.ticks // 2:
                    s.put(keys.error(self.sim, agent_id), encode("error", {
                        "id": agent_id, "tick": tick, "key": keys.act(self.sim, agent_id),
                        "reason": "conformance check: agents must survive error messages"}),
                        encoding=ENCODING)
                deadline = time.monotonic() + self.tick_timeout
                while not log.answered_tick(tick):
                    left = deadline - time.monotonic()
                    if left <= 0 or not self._take(log, tick, left):
                        break
            time.sleep(min(0.2, self.tick_timeout))
            self._drain(log, self.ticks - 1)
        finally:
            sense_q.undeclare()
            pub.undeclare()
        log.report(self.report, self.ticks, sonar="sonar" in self.sensors)
        if hostile_at is not None:
            later = range(hostile_at, self.ticks)
            missed = [t for t in later if not log.answered_tick(t)]
            self.report.check(
                not missed and not log.bad_tick,
                "hostile: forged and malformed messages are dropped (every real tick answered, "
                "none of them acted on)",
                f"{len(hostile_messages(self.sim, agent_id, 0, {}))} put before the sense of "
                f"tick {hostile_at}" + (f"; ticks missed after them: {missed[:8]}" if missed
                                        else "") + (f"; {log.bad_tick[0]}" if log.bad_tick
                                                    else ""))
        side = {name: SideLog(name, agent_id) for name in ("eval", "tx")}
        while not self.side.empty():
            stream, key, payload = self.side.get()
            side[stream].add(key, payload, decode)
        for entry in side.values():
            entry.report(self.report)

    def _sense(self, agent_id: int, tick: int, log: ActLog) -> dict[str, Any]:
        """The sense of ``tick``, its sonar as the world's would be (SPEC §4.4).

        Once the agent commands its sonar, it reads only after a ping: ``max_range`` on every
        beam otherwise.
        """
        sensors = synthetic_sensors(self.sensors, tick, self.descriptions)
        if "sonar" in sensors and not log.sonar_reads(tick):
            sensors["sonar"] = [SONAR_PARAMS["sonar_max_range"]] * len(sensors["sonar"])
            log.quiet += 1
        return {"v": VERSION, "id": agent_id, "tick": tick, "time": tick * self.dt,
                "sensors": sensors, "conformance_extra": "readers ignore unknown keys"}

    def _take(self, log: ActLog, tick: int | None, timeout: float) -> bool:
        try:
            key, payload = self.acts.get(timeout=timeout)
        except queue.Empty:
            return False
        log.add(key, payload, tick, decode_act)
        return True

    def _drain(self, log: ActLog, tick: int | None) -> int:
        count = 0
        while self._take(log, tick, 0.0):
            count += 1
        return count


def run(args: argparse.Namespace) -> int:
    """Run the checker with parsed arguments; print the report; 0 when nothing failed."""
    from shoal.bus import net

    try:
        options = net.NetworkOptions.coerce(args)
        keys.prefix(options.sim)
        session = net.open_session(options, role="hub")
    except (ProtocolError, net.NetworkError) as exc:
        print(f"shoal conform: {exc}", file=sys.stderr)
        return 2
    sim = options.sim
    sensors = tuple(args.sensors.split(",")) if args.sensors else SENSOR_SUITE
    descriptions = suites = None
    if args.scenario:
        try:
            descriptions, suites = scenario_sensors(args.scenario)
        except ShoalError as exc:
            session.close()
            print(f"shoal conform: {exc}", file=sys.stderr)
            return 2
    with session:
        world = MinimalWorld(session, sim, ticks=args.ticks, timeout=args.timeout,
                             tick_timeout=args.tick_timeout, agent_id=args.id, sensors=sensors,
                             hostile=args.hostile, descriptions=descriptions, suites=suites)
        print(f"shoal conform: waiting for an agent to join {keys.join(sim)} "
              f"(timeout {args.timeout} s)", flush=True)
        report = world.run()
    if args.json:
        print(json.dumps(report.as_dict(), indent=1))
    else:
        print(report.render())
    return 0 if report.passed else 1


def scenario_sensors(name: str) -> tuple[dict[str, Any], dict[str, tuple[str, ...]]]:
    """A scenario's sensors by name (its own, named by ``use``, too) and each kind's suite."""
    from shoal.scenarios import load
    from shoal.world.build import build_kinds
    from shoal.world.sensors import SensorModel

    scenario = load(name)
    kinds = build_kinds(scenario)
    model = SensorModel.from_config(dict(scenario.sensors), kinds,
                                    where=scenario.where("sensors"))
    order = model.names
    suites = {k.name: tuple(n for n in order if n in model.suite(k.name)) for k in kinds}
    return {s.name: s for s in model.catalog}, suites


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal conform``."""
    parser = subparsers.add_parser(
        "conform", help="check a running agent of any language against protocol/SPEC.md",
        description=__doc__.splitlines()[0])
    _arguments(parser)
    parser.set_defaults(func=run)
    return parser


def _arguments(parser: argparse.ArgumentParser) -> None:
    from shoal.argtypes import AGENT_ID, count, seconds
    from shoal.bus import flags

    parser.add_argument("--ticks", type=count(1), default=10,
                        help="sense/act exchanges (default 10)")
    parser.add_argument("--timeout", type=seconds(0.0, open_low=True), default=20.0,
                        help="seconds to wait for the join and the token (default 20)")
    parser.add_argument("--tick-timeout", type=seconds(0.0, open_low=True), default=2.0,
                        help="seconds to wait for each act (default 2)")
    parser.add_argument("--id", type=AGENT_ID, default=None,
                        help="id to assign when the join asks for none (default 0)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--sensors", default="",
                       help=f"comma-separated suite to send (default {','.join(SENSOR_SUITE)})")
    which.add_argument("--scenario", default=None, metavar="SCENARIO",
                       help="answer the join with the asked kind's suite in this scenario (a "
                            "file or a packaged name) and send its sensors, those it names "
                            "with use = \"module:attr\" too")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--hostile", action="store_true",
                        help="also put forged and malformed messages the agent must drop "
                             "(SPEC §6.1) and check it goes on acting on every real tick")
    flags.add_network_arguments(parser, role="hub")  # the checker stands where the world would


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m shoal.protocol.conform",
                                     description=__doc__.splitlines()[0])
    _arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
