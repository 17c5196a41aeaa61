"""Find every scenario error before any process starts: ``shoal check``, ``shoal run``'s first step.

:func:`check_scenario` does in one process, in a few seconds, what the world, router, analyzer
and agents would each find only after their launch: it parses the file, builds the world model
and the initial state (terrain, water, kinds, sensors, placements; kernels are not compiled),
parses the ``[channel]`` table as the router does and instantiates the ``[metrics]`` as the
analyzer does, imports every group's behaviour (found as ``shoal agent`` finds it: installed
packages, the scenario's folder, the working directory) and checks its ``params`` against
what the behaviour declares (:attr:`~shoal.agents.behaviour.Behaviour.accepts`), and checks
that a ``command`` group's executable exists. Every error is a :class:`~shoal.errors.ShoalError`
naming the file, the key and what was expected.

``shoal scenarios`` lists the packaged scenarios, one line each.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shoal.argtypes import OVERRIDE_SEED, add_scenario_arguments, count
from shoal.errors import ScenarioError, ShoalError


@dataclass(frozen=True)
class Checked:
    """A scenario that passed every check, with what the checks built."""

    scenario: Any
    model: Any
    behaviours: tuple[str, ...]  # per group: the class's qualified name, or the command
    metrics: tuple[str, ...]


def with_overrides(scenario: Any, *, seed: int | None = None, mode: str | None = None) -> Any:
    """``scenario`` with the command line's ``--seed`` and ``--mode`` applied."""
    if seed is not None:
        scenario = dataclasses.replace(
            scenario, simulation=dataclasses.replace(scenario.simulation, seed=int(seed)))
    if mode is not None:
        scenario = dataclasses.replace(scenario,
                                       clock=dataclasses.replace(scenario.clock, mode=mode))
    return scenario


def check_scenario(scenario_arg: str | None, *, seed: int | None = None,
                   mode: str | None = None) -> Checked:
    """Every check of the module text; ShoalError at the first problem."""
    from shoal.scenarios import load
    from shoal.world.build import build_initial_state, build_model

    scenario = with_overrides(load(scenario_arg), seed=seed, mode=mode)
    model = build_model(scenario, warm=False)
    build_initial_state(model, scenario)
    if scenario.channel:
        from shoal.router.config import ChannelConfig

        ChannelConfig.from_config(scenario.channel, where=scenario.where("channel"))
    behaviours = tuple(_check_group(scenario, i, g) for i, g in enumerate(scenario.agents))
    return Checked(scenario, model, behaviours, _check_metrics(scenario))


def _check_group(scenario: Any, index: int, group: Any) -> str:
    where = scenario.where(f"agents[{index}]")
    if getattr(group, "language", "python") == "rust":  # the scenario parser checked the name;
        return f"rust {group.behaviour} (shoal-host)"  # shoal.rust.require checks the binaries
    if group.command:
        exe = group.command[0]
        if shutil.which(exe) is None and not Path(scenario.base_dir, exe).is_file():
            raise ScenarioError(f"{where}.command", f"no executable {exe!r} on PATH or in "
                                                    f"{scenario.base_dir}")
        return " ".join(group.command)
    from shoal.agents.behaviour import check_params
    from shoal.agents.cli import behaviour_for

    try:
        cls = behaviour_for(group.kind, group.behaviour, [scenario.base_dir])
    except ShoalError as exc:
        raise ScenarioError(f"{where}.behaviour", str(exc)) from None
    check_params(cls, group.params, f"{where}.params")
    return f"{cls.__module__}:{cls.__qualname__}"


def _check_metrics(scenario: Any) -> tuple[str, ...]:
    from shoal.analyzer.context import Setup
    from shoal.analyzer.metrics import load_metrics

    metrics = load_metrics(Setup.from_scenario(scenario), where=scenario.where("metrics"))
    return tuple(m.name for m in metrics)


def summary(checked: Checked, *, ticks: int | None = None) -> list[str]:
    """What the scenario declares, a few lines (``shoal check``'s output)."""
    s, model = checked.scenario, checked.model
    dt = float(s.clock.cycle)
    total = ticks if ticks is not None else s.simulation.total_ticks(dt)
    heights = model.terrain.heights
    ny, nx = heights.shape
    sx, sy = (nx - 1) * model.terrain.spacing[0], (ny - 1) * model.terrain.spacing[1]
    lines = [f"{s.label}: ok — {s.simulation.description}".rstrip(" —"),
             f"  simulation {s.name}: seed {s.simulation.seed}, {total} ticks of {dt * 1e3:g} ms "
             f"= {total * dt:g} s simulated, {s.clock.mode}",
             f"  terrain: {nx} x {ny} vertices over {sx:g} x {sy:g} m, seabed "
             f"{float(heights.min()):.1f} .. {float(heights.max()):.1f} m",
             f"  features on: {', '.join(k for k, v in vars(s.features).items() if v) or 'none'}",
             f"  agents: {s.num_agents} in {len(s.agents)} groups"]
    for group, behaviour in zip(s.agents, checked.behaviours, strict=True):
        ids = group.ids
        span = f"{ids[0]}" if len(ids) == 1 else f"{ids[0]}..{ids[-1]}"
        params = ", ".join(f"{k}={v}" for k, v in group.params.items())
        lines.append(f"    {span:>7}  {group.count} x {group.kind}: {behaviour}"
                     + (f" ({params})" if params else ""))
    sensors = model.sensors
    for kind in model.bodies.kinds:
        suite = [n for n in sensors.names if n in sensors.suite(kind.name)]
        lines.append(f"  sensors of {kind.name}: {', '.join(suite) or 'none'}")
    own = [f"{x.name} ({s.sensors[x.name]['use']})" for x in sensors.catalog
           if x.name in s.sensors and "use" in s.sensors[x.name]]
    if own:
        lines.append(f"  the scenario's own sensors: {', '.join(own)}")
    channel = s.channel.get("model", "ideal") if s.channel else None
    lines.append(f"  channel: {channel} (the router runs)" if channel else
                 "  channel: none (no router; agents cannot message each other)")
    lines.append(f"  metrics: {', '.join(checked.metrics)}")
    for fault in s.faults:
        lines.append(f"  fault at {fault.at:g} s (tick {round(fault.at / dt)}): kill "
                     f"{', '.join(map(str, fault.kill))}")
    return lines


def describe_packaged() -> list[str]:
    """One line per packaged scenario: name, agents, length, description."""
    from shoal.scenarios import load, packaged

    lines = []
    names = packaged()
    width = max(map(len, names), default=0)
    for name in names:
        try:
            s = load(name)
        except ShoalError as exc:  # a broken packaged file is a bug: say so, list the rest
            lines.append(f"{name:<{width}}  (cannot be read: {exc})")
            continue
        ticks = s.simulation.total_ticks(float(s.clock.cycle))
        lines.append(f"{name:<{width}}  {s.num_agents:>3} agents, {ticks * s.clock.cycle:g} s "
                     f"{s.clock.mode}  {s.simulation.description}")
    return lines


def _check_cli(args: argparse.Namespace) -> int:
    try:
        checked = check_scenario(args.scenario, seed=args.seed, mode=args.mode)
    except ShoalError as exc:
        print(f"shoal check: {exc}", file=sys.stderr)
        return 2
    print("\n".join(summary(checked, ticks=args.ticks)))
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal check``."""
    p = subparsers.add_parser(
        "check", help="validate a scenario and summarise it (a dry run: nothing is started)",
        description="Do every check `shoal run` does before it starts a process: parse the "
                    "file, build the world model, the channel and the metrics, import the "
                    "behaviours and check their params. Exit status 2 on the first error.")
    add_scenario_arguments(p, seed=OVERRIDE_SEED)
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None)
    p.add_argument("--ticks", type=count(1), default=None, metavar="N")
    p.set_defaults(func=_check_cli)
    return p


def add_scenarios_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal scenarios``."""
    p = subparsers.add_parser("scenarios", help="list the packaged scenarios",
                              description="One line per packaged scenario (run one with "
                                          "`shoal run NAME`, inspect it with `shoal check NAME`).")
    p.set_defaults(func=lambda args: print("\n".join(describe_packaged())) or 0)
    return p
