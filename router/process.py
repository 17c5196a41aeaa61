"""The router process: ``shoal router [SCENARIO]``, its own Zenoh peer.

It loads the scenario's ``[channel]`` table (and ``[water]`` for the sound-speed column),
opens a session with the shared networking flags (:mod:`shoal.bus.net`), fetches the heightfield
once from the ``world/terrain`` queryable (retrying until the world answers; never
re-generated), then subscribes to ``tx/*``, ``world/state`` and ``world/clock``. Zenoh's
callback threads only enqueue payloads; one loop thread feeds them, in arrival order, to
:class:`shoal.router.core.RouterCore` and publishes what it returns:

- ``rx/<id>`` (reliable, BLOCK) — delivered frames, when the simulated clock has passed the
  last bit's arrival (SPEC §4.12);
- ``error/<id>`` — why a tx was rejected (malformed, oversized, wrong medium, unknown
  destination, dead sender); the router keeps going (SPEC §4.10, §6);
- ``router/links`` (DROP) — per tick with traffic, one row per decided link (SPEC §4.15);
- ``router/events`` (``events`` kind, SPEC §4.7 layout) — per tick with traffic or rejections:
  ``{type: "links", delivered, corrupted, below_threshold, ...}`` and ``{type: "rejected",
  id?, key, reason}``; the same events, each tagged ``source: "router"``, also go on
  ``world/events`` so that one subscription sees every delivery, loss and rejection;
- ``router/stats`` (queryable) — cumulative counts per link (see docs/router.md).

Every inbound message is checked before the core believes it (protocol/SPEC.md §6): a
``world/state`` must decode, carry the scenario's agent count, finite floats and a tick after the
last one by at most :data:`STATE_STEP` (:class:`~shoal.protocol.ticks.TickFollower`; a forged
tick 2^62 once froze every later delivery); a ``world/clock`` is taken for its ``dt`` only when
its tick is within that step of the states' (the two streams reach the loop through different
callback threads, so a clock may come a few ticks before its state). Bad ones are dropped,
counted (``bad_states``, ``bad_clocks``) and the first few logged.

It stops on SIGINT/SIGTERM, and when the world's liveliness token is gone
(:class:`shoal.bus.worldwatch.WorldWatch`), however it was started. A world that hangs or is
cut off from the router is waited for; when its token returns the router takes its next state
as it is (the ticks jumped over the outage) and goes on from there.
"""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import threading
from typing import Any

import msgpack
import numpy as np
import zenoh

from shoal import protocol
from shoal.bus import flags, net
from shoal.bus.iothreads import batch_zenoh_threads
from shoal.bus.worldwatch import WorldWatch, exit_at_once
from shoal.errors import ProtocolError, ShoalError
from shoal.protocol import keys
from shoal.protocol.ticks import TickFollower
from shoal.router import parallel
from shoal.router.config import ChannelConfig
from shoal.router.core import Output, RouterCore
from shoal.router.los import LineOfSight
from shoal.router.precompile import warm_up
from shoal.router.sound import SoundSpeed
from shoal.signals import on_stop_signals

log = logging.getLogger("shoal.router")
ENCODING = protocol.ENCODING
READY_TIMEOUT = 30.0
"""Wall seconds the router waits for the world to answer before it announces itself anyway."""
STATE_STEP = 1000
"""The largest tick step one ``world/state`` may take (a longer one needs a run of states)."""
MAX_DT = 3600.0
LOGGED = 5
"""Bad messages of each kind logged with their reason (the rest are counted)."""


def fetch_terrain(
    session: zenoh.Session, sim: str, stop: threading.Event, timeout_s: float = 2.0
) -> dict[str, Any] | None:
    """The decoded ``world/terrain`` reply, retrying until the world answers or ``stop``."""
    while not stop.is_set():
        try:
            for reply in session.get(keys.terrain(sim), timeout=timeout_s):
                if reply.ok is not None:
                    return protocol.decode("terrain", reply.ok.payload.to_bytes())
        except (zenoh.ZError, ProtocolError) as exc:
            log.warning("terrain: %s", exc)
        stop.wait(0.2)
    return None


def line_of_sight_from(
    terrain: dict[str, Any], step_m: float, engine: str = "terrain"
) -> LineOfSight:
    """The router's LOS helper over the world's heightfield message."""
    heights = protocol.unpack_array(terrain["heights"], "<f8", (terrain["ny"], terrain["nx"]),
                                    "terrain.heights")
    return LineOfSight.build(heights, tuple(terrain["origin"]), tuple(terrain["spacing"]),
                             step=step_m, engine=engine)


def sound_speed_for(channel: ChannelConfig, scenario: Any, min_height_m: float) -> SoundSpeed:
    """The acoustic paths' sound speed: a fixed one, or by default the scenario's water column.

    The column (``sound_speed = "column"``, TEOS-10 via gsw, the same profile the world's
    sensors read) is tabulated once down past the deepest terrain, so a path's travel time is
    its length times the mean slowness over the depths it crosses: the harmonic-mean speed.
    """
    acoustic = channel.acoustic
    if acoustic is None or acoustic.sound_speed != "column":
        return SoundSpeed.fixed(1500.0 if acoustic is None else float(acoustic.sound_speed))
    from shoal.world.water import WaterModel

    deepest = max(-min_height_m, 1.0)
    water = WaterModel.from_config(scenario.water, where=scenario.where("water"),
                                   deepest=deepest)
    return SoundSpeed.profile(water.sound_speed_at, deepest + 10.0)


class RouterProcess:
    """Session-side declarations around one :class:`RouterCore`."""

    def __init__(self, core: RouterCore, session: zenoh.Session, sim: str,
                 n_agents: int | None = None) -> None:
        self.core = core
        self.session = session
        self.sim = sim
        self.n_agents = n_agents  # the scenario's; None: not checked (tests of the core)
        self.ticks = TickFollower(STATE_STEP)
        self.bad: dict[str, int] = {"state": 0, "clock": 0}
        self.watch: WorldWatch | None = None
        self.inbox: queue.SimpleQueue[tuple[str, str, bytes]] = queue.SimpleQueue()
        self.lock = threading.Lock()
        self.rx_publishers: dict[int, zenoh.Publisher] = {}
        self.delivered = 0
        self.world_gone = ""  # what the world watch said as the run ended, if it ended so
        self.declared: list[Any] = []

    def declare(self) -> None:
        s, sim = self.session, self.sim
        self.links_pub = s.declare_publisher(
            keys.links(sim), encoding=ENCODING, congestion_control=zenoh.CongestionControl.DROP)
        self.events_pub = s.declare_publisher(
            keys.router_events(sim), encoding=ENCODING,
            congestion_control=zenoh.CongestionControl.BLOCK)
        self.world_events_pub = s.declare_publisher(
            keys.events(sim), encoding=ENCODING, congestion_control=zenoh.CongestionControl.BLOCK)
        self.watch = WorldWatch(s, sim, on_return=self._world_back)
        self.declared = [
            s.declare_subscriber(keys.tx_wildcard(sim), self._on("tx")),
            s.declare_subscriber(keys.state(sim), self._on("state")),
            s.declare_subscriber(keys.clock(sim), self._on("clock")),
            s.declare_subscriber(keys.events(sim), self._on_events),
            s.declare_queryable(keys.router_stats(sim), self._on_stats),
            self.links_pub, self.events_pub, self.world_events_pub,
        ]  # fmt: skip

    def _on(self, kind: str):
        put = self.inbox.put
        watch = self.watch if kind in ("state", "clock") else None

        def callback(sample: zenoh.Sample) -> None:
            if watch is not None:
                watch.heard()  # on arrival: how long the world was silent before an outage
            put((kind, str(sample.key_expr), sample.payload.to_bytes()))

        return callback

    def _world_back(self) -> None:
        """The world's token reappeared after an outage (a cut link, a hang): the states jumped.

        Queued in arrival order, so the loop forgets the last tick just before the first state
        that follows the outage and resynchronises on it.
        """
        self.inbox.put(("return", "", b""))

    def _on_events(self, sample: zenoh.Sample) -> None:
        """The world's ``stop`` event: once its token goes, the run is over (no 30 s wait).

        The world's last clock and state come 0.25 s or more before its token goes (it lets
        its queues drain), which on a loaded machine can look like the silence of a hung
        world; the stop event says it is not. Only the bytes are looked at unless they
        mention a stop (the router's own tagged events come back here too).
        """
        data = sample.payload.to_bytes()
        if b"stop" not in data or self.watch is None:
            return
        try:
            events = protocol.decode("events", data)["events"]
        except ShoalError:
            return
        if any(e.get("type") == "stop" and e.get("source") != "router" for e in events):
            self.watch.announce_stop()

    def _on_stats(self, query: zenoh.Query) -> None:
        try:
            with self.lock:
                stats = self.core.stats()
            query.reply(query.key_expr, msgpack.packb(stats, use_bin_type=True),
                        encoding=ENCODING)
        except Exception as exc:  # a failed reply must not reach zenoh's thread
            log.warning("stats reply failed: %s", exc)

    def handle(self, kind: str, key: str, payload: bytes) -> None:
        """Feed one inbound payload to the core and publish what it returns."""
        if kind == "return":
            self.ticks.forget()
            log.warning("router %s: the world is back; resynchronising on its next state",
                        self.sim)
            return
        with self.lock:
            if kind == "tx":
                try:
                    key_id: int | None = keys.parse_id(key, "tx")
                except ProtocolError:
                    key_id = None
                out = self.core.on_tx(key, key_id, payload)
            else:
                try:
                    msg = self._checked(kind, payload)
                except ProtocolError as exc:
                    self.bad[kind] += 1
                    if self.bad[kind] <= LOGGED:
                        log.warning("router: dropped a bad %s message (%d so far): %s", kind,
                                    self.bad[kind], exc)
                    return
                if kind == "clock":
                    if msg is not None:
                        self.core.on_clock(msg)
                    return
                out = self.core.on_state(msg)
        self.publish(out)

    def _checked(self, kind: str, payload: bytes) -> dict[str, Any] | None:
        """A decoded state or clock the router may believe (ProtocolError naming the field).

        None for a clock that comes before any state (nothing to compare it with yet).
        """
        msg = protocol.decode(kind, payload)
        tick = msg["tick"]
        if kind == "clock":
            if not 0.0 < msg["dt"] <= MAX_DT:
                raise ProtocolError(f"clock.dt: expected seconds in (0, {MAX_DT:g}], got "
                                    f"{msg['dt']!r}")
            known = self.ticks.tick
            if known is None:
                return None
            if not known - STATE_STEP <= tick <= known + STATE_STEP:
                raise ProtocolError(f"clock.tick: {tick} is not near the states' tick {known}")
            return msg
        if self.n_agents is not None:
            protocol.check_state(msg, self.n_agents)
        problem = self.ticks.check(tick)
        if problem is not None:
            raise ProtocolError(f"state.tick: {problem}")
        return msg

    def publish(self, out: Output) -> None:
        for agent_id, msg in out.rx:
            pub = self.rx_publishers.get(agent_id)
            if pub is None:
                pub = self.rx_publishers[agent_id] = self.session.declare_publisher(
                    keys.rx(self.sim, agent_id), encoding=ENCODING,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                    reliability=zenoh.Reliability.RELIABLE)
            pub.put(protocol.encode("rx", msg))
            self.delivered += 1
        for agent_id, msg in out.errors:
            self.session.put(keys.error(self.sim, agent_id), protocol.encode("error", msg),
                             encoding=ENCODING)
        if out.links is not None:
            self.links_pub.put(protocol.encode("links", out.links))
        if out.events is not None:
            self.events_pub.put(protocol.encode("events", out.events))
            tagged = [{**event, "source": "router"} for event in out.events["events"]]
            self.world_events_pub.put(protocol.encode("events", {**out.events, "events": tagged}))

    def run(self, stop: threading.Event) -> None:
        noted = False
        while not stop.is_set():
            if self.watch is not None and self.watch.gone():
                log.info("router %s: %s; stopping", self.sim, self.watch.farewell())
                self.world_gone = self.watch.farewell()
                return
            if self.watch is not None and self.watch.lost() != noted:
                noted = not noted
                if noted:
                    log.warning("router %s: the world fell silent and its token went (it hangs "
                                "or the link is cut); waiting up to %g s for it", self.sim,
                                self.watch.window)
            try:
                item = self.inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                self.handle(*item)
            except Exception:  # never let one message stop the router
                log.exception("router: failed to handle %s", item[1])

    def close(self) -> None:
        if self.watch is not None:
            self.watch.close()
        net.undeclare_all([*self.declared, *self.rx_publishers.values()])


def main(
    scenario_name: str | None, *, sim: str | None, seed: int | None, config: zenoh.Config,
    settle_ticks: int | None = None, quiet: bool = False,
) -> int:
    """Run the router until SIGINT/SIGTERM; returns the exit code."""
    from shoal.scenarios import load

    try:
        scenario = load(scenario_name)
        channel = ChannelConfig.from_config(scenario.channel, where=scenario.where("channel"))
        parallel.threads()  # a bad SHOAL_ROUTER_THREADS is refused before anything starts
    except ShoalError as exc:
        print(f"shoal router: {exc}", file=sys.stderr)
        return 2
    sim = net.check_sim_name(sim or scenario.name)
    seed = scenario.simulation.seed if seed is None else seed
    stop = threading.Event()
    on_stop_signals(stop.set)
    session = net.open_session(config)
    process = None
    try:
        los = sound = None
        if channel.model != "ideal":
            terrain = fetch_terrain(session, sim, stop)
            if terrain is None:
                return 0
            los = line_of_sight_from(terrain, channel.los_step_m, channel.los_engine)
            sound = sound_speed_for(channel, scenario, float(np.min(los.heights)))
        warm_up(channel, seed=seed, los=los, sound=sound)
        core = RouterCore(channel, seed=seed, los=los, sound=sound, settle_ticks=settle_ticks)
        process = RouterProcess(core, session, sim, n_agents=len(scenario.agent_kinds))
        process.declare()
        # "up" means the world routes to us: a lockstep world does not wait for the router.
        # world/terrain is the one queryable every world (and every test's stand-in) serves.
        net.wait_until_reachable(session, keys.terrain(sim), READY_TIMEOUT, stop)
        batch_zenoh_threads()  # linked: Zenoh's I/O threads stop preempting the router's own
        if not quiet:
            print(f"router {sim}: channel {channel.model}, seed {seed}", flush=True)
        process.run(stop)
    finally:
        if process is not None:
            process.close()
            if not quiet:
                gone = f"{process.world_gone}; " if process.world_gone else ""
                print(f"router {sim}: {gone}stopped after {process.delivered} deliveries, "
                      f"{process.core.rejected} rejected messages, {process.bad['state']} bad "
                      f"states, {process.bad['clock']} bad clocks dropped", flush=True)
        session.close()
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal router``."""
    from shoal.argtypes import OVERRIDE_SEED, add_scenario_arguments, count

    p = subparsers.add_parser(
        "router", help="run the channel-model router for a scenario",
        description="Carry tx/<id> frames to rx/<id> through the scenario's [channel] model "
                    "(ideal, acoustic, optical), with terrain line of sight from world/terrain.")
    add_scenario_arguments(p, seed=OVERRIDE_SEED)
    p.add_argument("--settle-ticks", type=count(0), default=None, metavar="N",
                   help="decide receptions N ticks after their last bit, so frames up to N "
                        "ticks late still count (default: the scenario's [channel] "
                        "settle_ticks, else 1)")
    p.add_argument("--quiet", action="store_true", help="no start/stop lines on stdout")
    flags.add_network_arguments(p)
    p.set_defaults(func=_run_cli)
    return p


def _run_cli(args: argparse.Namespace) -> int:
    from shoal.scenarios import load

    try:
        if args.sim is None:  # like the world: the scenario's name, so the hub is found
            args.sim = load(args.scenario).name
        config = net.config_from_args(args)
    except ShoalError as exc:
        print(f"shoal router: {exc}", file=sys.stderr)
        return 2
    code = main(args.scenario, sim=args.sim, seed=args.seed, config=config,
                settle_ticks=args.settle_ticks, quiet=args.quiet)
    exit_at_once(code)  # the session is closed: skip a second of interpreter teardown
    return code
