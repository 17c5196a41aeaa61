"""``shoal world``: the world process's command line and :func:`main`, its embeddable entry.

:func:`main` takes plain arguments (the scenario, overrides, a ``zenoh.Config``), so another
program can run a world without argparse; :func:`add_parser` registers the subcommand for
``shoal.cli``. The process itself is :mod:`shoal.world.runtime.process`.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import sys
from typing import Any

import zenoh

from shoal.protocol import keys
from shoal.world.runtime.engine import ClockSettings, ModelEngine
from shoal.world.runtime.native import NativeLoopError
from shoal.world.runtime.priority import add_priority_argument, raise_priority
from shoal.world.runtime.process import WorldProcess, serve


def settings_for(scenario: Any, *, sim: str | None = None, mode: str | None = None,
                 ticks: int | None = None, lockstep_timeout: float | None = None,
                 join_timeout: float | None = None, dt: float) -> ClockSettings:
    """The clock settings of a scenario with command-line overrides applied."""
    clock = scenario.clock
    return ClockSettings(
        sim=sim or scenario.simulation.name,
        seed=int(scenario.simulation.seed),
        mode=mode or clock.mode,
        cycle=float(clock.cycle),
        lockstep_timeout=float(clock.lockstep_timeout if lockstep_timeout is None
                               else lockstep_timeout),
        join_timeout=float(clock.join_timeout if join_timeout is None else join_timeout),
        max_ticks=int(ticks) if ticks is not None else scenario.simulation.total_ticks(dt),
    )


def load_scenario(scenario: str | None, *, seed: int | None = None,
                  cycle: float | None = None) -> Any:
    """The parsed scenario with ``--seed`` and ``--cycle`` applied (ShoalError if bad)."""
    from shoal.errors import ShoalError
    from shoal.scenarios import load

    parsed = load(scenario)
    if seed is not None:
        parsed = dataclasses.replace(
            parsed, simulation=dataclasses.replace(parsed.simulation, seed=int(seed)))
    if cycle is not None:
        if not math.isfinite(cycle) or cycle <= 0:
            raise ShoalError(f"--cycle: expected a positive number of seconds, got {cycle}")
        parsed = dataclasses.replace(
            parsed, clock=dataclasses.replace(parsed.clock, cycle=float(cycle)))
    return parsed


def main(scenario: str | None = None, *, sim: str | None = None, mode: str | None = None,
         cycle: float | None = None, seed: int | None = None, ticks: int | None = None,
         lockstep_timeout: float | None = None, join_timeout: float | None = None,
         config: zenoh.Config | None = None, quiet: bool = False, wait_go: bool = False,
         priority: str = "auto", state_digest: bool = False) -> int:
    """Run the world for ``scenario`` (a path or packaged name; None: the default scenario).

    ``cycle`` overrides ``[clock] cycle`` (the simulated dt and the realtime period), ``seed``
    the scenario seed, ``ticks`` the run length (default: the scenario's duration);
    ``wait_go`` holds the clock until ``ctl start``; ``priority`` is the realtime world's
    scheduling priority (:mod:`shoal.world.runtime.priority`). The first line on stdout says
    where the world listens (the port the kernel gave it when the endpoint asked for port 0),
    the next what became of the priority when one was asked for. With ``state_digest`` every
    ``world/state`` message is folded into a SHA-256 digest, printed when the world stops: two
    lockstep runs of one seed print the same one.
    """
    from shoal.bus import net
    from shoal.errors import ShoalError

    try:
        parsed = load_scenario(scenario, seed=seed, cycle=cycle)
        if sim is not None:
            keys.prefix(sim)  # checks the name
        engine = ModelEngine(parsed)
        settings = settings_for(parsed, sim=sim, mode=mode, ticks=ticks,
                                lockstep_timeout=lockstep_timeout, join_timeout=join_timeout,
                                dt=engine.dt)
        said = raise_priority(priority, settings.mode)
    except ShoalError as exc:
        print(f"shoal world: {exc}", file=sys.stderr)
        return 2
    if config is None:
        config = net.default_config()
    world_box: list[WorldProcess] = []

    def ready(world: WorldProcess) -> None:
        world_box.append(world)
        if state_digest:
            world.outbox.state_digest = hashlib.sha256()
        endpoints = world.listening
        lines = [f"world {settings.sim}: listening on {' '.join(endpoints) or '(nothing)'}"]
        for note in (said, world.loop_note):
            if note:
                lines.append(f"world {settings.sim}: {note}")
        print("\n".join(lines), flush=True)  # one write: the launcher reads both together
        if not quiet:
            waits = "the launcher's go, then " if wait_go else ""
            print(f"world {settings.sim}: {engine.n_agents} agents, {settings.mode}, "
                  f"dt {engine.dt:g} s, {settings.max_ticks} ticks; waiting for {waits}joins "
                  f"(up to {settings.join_timeout:g} s)", flush=True)

    try:
        code = serve(engine, settings, config, on_ready=ready, wait_go=wait_go)
    except (net.NetworkError, NativeLoopError) as exc:  # e.g. an endpoint already in use
        print(f"shoal world: {exc}", file=sys.stderr)
        return 2
    if world_box:
        print_end(world_box[0], settings.sim, quiet=quiet, state_digest=state_digest)
    return code


def print_end(world: WorldProcess, sim: str, *, quiet: bool, state_digest: bool) -> None:
    """What a world that ran prints when it stops: its stop lines, the digest if asked for."""
    if not quiet:
        print_stopped(sim, world.status())
    if state_digest:
        print(f"world {sim}: world/state sha256 {world.outbox.state_digest.hexdigest()}",
              flush=True)


def print_stopped(sim: str, st: dict[str, Any]) -> None:
    """The two lines a world prints when it stops: its counters and its time per section."""
    print(f"world {sim}: stopped at tick {st['tick']} after {st['cycles']} cycles, "
          f"{st['mean_cycle_rate']:.1f} cycles/s ({st['deadline_misses']} deadline misses, "
          f"{st['lockstep_timeouts']} lockstep timeouts, {st['rejected']} rejected messages, "
          f"{st['acts_accepted']} acts accepted)",
          flush=True)
    sections = ", ".join(f"{k} {v:.3f}" for k, v in st["cycle_ms"].items())
    print(f"world {sim}: ms per cycle: {sections} (acts handled: "
          f"{st['act_handling_ms']:.3f})", flush=True)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal world``."""
    from shoal.argtypes import OVERRIDE_SEED, add_scenario_arguments, count, seconds
    from shoal.bus import flags

    p = subparsers.add_parser(
        "world", help="run the world process for a scenario",
        description="Run the world: owns the model, publishes sense/state/clock/events, "
                    "collects acts, serves world/join, world/ctl, world/terrain.")
    add_scenario_arguments(p, seed=OVERRIDE_SEED)
    p.add_argument("--sim", default=None, help="simulation name (default: the scenario's)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                   help="clock mode (default: the scenario's [clock] mode)")
    p.add_argument("--cycle", type=seconds(0.0, 3600.0, open_low=True), default=None, metavar="S",
                   help="cycle length in seconds (simulated dt and realtime period)")
    p.add_argument("--ticks", type=count(1), default=None, metavar="N",
                   help="stop after N ticks (default: the scenario's duration)")
    p.add_argument("--lockstep-timeout", type=seconds(0.0, 3600.0, open_low=True), default=None,
                   metavar="S")
    p.add_argument("--join-timeout", type=seconds(0.0, open_low=True), default=None, metavar="S")
    p.add_argument("--wait-go", action="store_true",
                   help="answer joins at once but start the join timeout and the clock only at "
                        "`shoal ctl start` (how `shoal run` starts the world)")
    p.add_argument("--quiet", action="store_true",
                   help="no start/stop lines on stdout (the listening line stays)")
    p.add_argument("--state-digest", action="store_true",
                   help="fold every world/state message into a SHA-256 digest and print it "
                        "when the world stops (two lockstep runs of one seed print the same)")
    add_priority_argument(p, "--priority")
    flags.add_network_arguments(p)
    p.set_defaults(func=_run_cli)
    return p


def _run_cli(args: argparse.Namespace) -> int:
    from shoal.bus import net

    return main(args.scenario, sim=args.sim, mode=args.mode, cycle=args.cycle, seed=args.seed,
                ticks=args.ticks, lockstep_timeout=args.lockstep_timeout,
                join_timeout=args.join_timeout, config=net.config_from_args(args),
                quiet=args.quiet, wait_go=args.wait_go, priority=args.priority,
                state_digest=args.state_digest)
