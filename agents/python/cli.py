"""``shoal agent KIND --id N``: run one Python agent (or a host of K) against a running world.

    shoal agent supporter --id 3 --params '{"range": 12.0}'
    shoal agent supporter --id 1 --count 10          # one process hosting agents 1..10
    shoal agent explorer --behaviour mypkg.mine:Seeker --connect tcp/10.0.0.5:7447

``--behaviour module:Class`` picks the class (a :class:`~shoal.agents.behaviour.Behaviour`;
its module is found on the installed path, then in each ``--path DIR``, then in the working
directory);
without it the kind's packaged behaviour is used (``explorer``, ``supporter``, ``beacon`` or
``node``, ``tender`` or ``auv``). ``--params`` is
a JSON object merged over the scenario group's ``params`` from the join reply.
"""

from __future__ import annotations

import argparse
import importlib
import json
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from shoal.agents.behaviour import Behaviour, check_params
from shoal.agents.runner import CHANNEL_FROM, DISPATCH, AgentError, AgentHost, AgentSpec
from shoal.argtypes import AGENT_ID, count, seconds
from shoal.bus import flags, net
from shoal.errors import ShoalError
from shoal.signals import on_stop_signals

DEFAULT_BEHAVIOURS = {
    "explorer": "shoal.agents.explorer:Explorer",
    "supporter": "shoal.agents.supporter:Supporter",
    "beacon": "shoal.agents.beacon:Beacon",
    "node": "shoal.agents.beacon:Beacon",
    "tender": "shoal.agents.tender:Tender",
    "auv": "shoal.agents.tender:Tender",
}


def load_behaviour(path: str, search: Sequence[str | Path] = ()) -> type[Behaviour]:
    """The class named by ``"module:Class"``; AgentError naming what is wrong.

    The module is looked up on the installed path first, then in each folder of ``search``
    (``--path``; ``shoal run`` passes the scenario's folder) and in the working directory. Those
    folders are appended to ``sys.path`` only once ``shoal`` itself is imported, so a folder
    holding a ``shoal/`` directory can never shadow the package (processes run with ``-P``).
    """
    module_name, sep, class_name = path.partition(":")
    if not sep or not module_name or not class_name:
        raise AgentError(f"--behaviour: expected module:Class, got {path!r}")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name.partition(".")[0]:
            raise AgentError(f"--behaviour {path}: cannot import {module_name}: {exc}") from exc
        module = _import_from(module_name, path, [*search, Path.cwd()])
    except ImportError as exc:
        raise AgentError(f"--behaviour {path}: cannot import {module_name}: {exc}") from exc
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type) or not callable(getattr(cls, "act", None)):
        raise AgentError(f"--behaviour {path}: {class_name} is not a class with an act method")
    return cls


def _import_from(module_name: str, path: str, folders: Sequence[str | Path]) -> Any:
    """Import ``module_name`` with ``folders`` appended to ``sys.path`` (after the installed)."""
    where = [str(Path(f).resolve()) for f in folders]
    for folder in where:
        if folder not in sys.path:
            sys.path.append(folder)
    try:
        return importlib.import_module(module_name)
    except ImportError as exc:
        raise AgentError(f"--behaviour {path}: cannot import {module_name}: {exc} (looked on "
                         f"the installed path and in {', '.join(dict.fromkeys(where))})") from exc


def behaviour_for(kind: str, path: str | None,
                  search: Sequence[str | Path] = ()) -> type[Behaviour]:
    """The behaviour class for ``kind``: ``path`` if given, else the kind's packaged one."""
    if path is None:
        path = DEFAULT_BEHAVIOURS.get(kind)
        if path is None:
            known = ", ".join(sorted(DEFAULT_BEHAVIOURS))
            raise AgentError(f"kind {kind!r} has no packaged behaviour (those are: {known}); "
                             "give --behaviour module:Class")
    return load_behaviour(path, search)


def parse_params(text: str | None) -> dict[str, Any]:
    if not text:
        return {}
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise AgentError(f"--params: not JSON: {exc}") from exc
    if not isinstance(value, dict):
        raise AgentError(f"--params: expected a JSON object, got {type(value).__name__}")
    return value


def main(kind: str, *, agent_id: int | None = None, count: int = 1,
         behaviour: str | None = None, params: dict[str, Any] | None = None,
         network: Any = None, join_timeout: float = 30.0, eval_interval: float = 0.1,
         dispatch: str = "auto", quiet: bool = False,
         path: Sequence[str | Path] = ()) -> int:
    """Join ``count`` agents of ``kind`` (ids ``agent_id..``) and run them until stopped.

    ``path``: folders to find the behaviour's module in (see :func:`load_behaviour`).
    """
    try:
        cls = behaviour_for(kind, behaviour, path)
        check_params(cls, params or {}, "--params")
        if count < 1:
            raise AgentError(f"--count: expected at least 1, got {count}")
        options = net.NetworkOptions.coerce(network or {})
        factory: Callable[[], Behaviour] = cls
        specs = [
            AgentSpec(kind=kind, behaviour=factory,
                      id=None if agent_id is None else agent_id + k, params=params or {})
            for k in range(count)
        ]
        session = net.open_session(options)
    except ShoalError as exc:
        print(f"shoal agent: {exc}", file=sys.stderr)
        return 2
    host = AgentHost(session, options.sim, specs, join_timeout=join_timeout,
                     eval_interval=eval_interval, dispatch=dispatch)
    previous = on_stop_signals(host.request_stop)
    try:
        try:
            infos = host.join()
        except AgentError as exc:
            print(f"shoal agent: {exc}", file=sys.stderr)
            return 1
        if not infos:
            return 0  # stopped (SIGINT/SIGTERM) while waiting for the world
        if not quiet:
            print(f"agents {host.id_text()} ({kind}, {cls.__name__}) joined {options.sim} "
                  f"({infos[0].mode}, dt {infos[0].dt:g} s)", flush=True)
        return host.run()
    finally:
        host.close()
        session.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal agent``."""
    p = subparsers.add_parser(
        "agent", help="run a Python agent (or a host of several) against a running world",
        description="Join a running world as agent(s) of KIND and run a Python behaviour.")
    p.add_argument("kind", help="the agent kind, a [kinds.<name>] of the world's scenario")
    p.add_argument("--id", type=AGENT_ID, default=None, metavar="N",
                   help="the slot to take (default: the first free slot of KIND)")
    p.add_argument("--count", type=count(1), default=1, metavar="K",
                   help="host K agents in this process, ids N..N+K-1 (default 1)")
    p.add_argument("--behaviour", default=None, metavar="MODULE:CLASS",
                   help="the behaviour class (default: the kind's packaged one)")
    p.add_argument("--path", action="append", default=[], metavar="DIR",
                   help="a folder to find the behaviour's module in, after the installed "
                        "packages (repeatable; the working directory is always searched last)")
    p.add_argument("--params", default=None, metavar="JSON",
                   help="behaviour parameters, merged over the scenario's")
    p.add_argument("--join-timeout", type=seconds(0.0, open_low=True), default=30.0, metavar="S",
                   help="give up when no world answers within S seconds (default 30)")
    p.add_argument("--eval-interval", type=seconds(0.0), default=0.1, metavar="S",
                   help="simulated seconds between eval/<id> reports (0: none; default 0.1)")
    p.add_argument("--dispatch", choices=DISPATCH, default="auto",
                   help="handle senses on Zenoh's thread (inline), a host thread fed by a queue "
                        "(thread), or a host thread draining one sense/* channel (channel); "
                        f"auto: channel from {CHANNEL_FROM} agents on or when this host holds "
                        "at least half of the world's agents, inline otherwise")
    p.add_argument("--quiet", action="store_true", help="no start line on stdout")
    flags.add_network_arguments(p)
    p.set_defaults(func=_run_cli)
    return p


def _run_cli(args: argparse.Namespace) -> int:
    try:
        params = parse_params(args.params)
    except AgentError as exc:
        print(f"shoal agent: {exc}", file=sys.stderr)
        return 2
    code = main(args.kind, agent_id=args.id, count=args.count, behaviour=args.behaviour,
                params=params, network=args, join_timeout=args.join_timeout,
                eval_interval=args.eval_interval, dispatch=args.dispatch, quiet=args.quiet,
                path=args.path)
    from shoal.bus.worldwatch import exit_at_once

    # the host and its session are closed; the behaviours' atexit handlers run, then the
    # interpreter's finalisation, which raced Zenoh's threads after a partition, is skipped
    exit_at_once(code, run_atexit=True)
    return code
