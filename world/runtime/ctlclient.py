"""``shoal ctl``: a small client of the world's ``world/ctl`` queryable.

``shoal ctl status``, ``pause``, ``resume``, ``step [N]``, ``stop``, ``set PARAM VALUE``; prints
the world's status as aligned ``name: value`` lines and exits 0 when the world applied the
command, 1 when it refused (the reason is printed), 3 when no world answered.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import zenoh

from shoal import protocol
from shoal.protocol import keys

EXIT_REFUSED = 1
EXIT_NO_WORLD = 3


def parse_value(text: str) -> Any:
    """A command-line value as a bool, int, float or string (``true``, ``3``, ``0.05``, ``x``)."""
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def build_request(cmd: str, args: list[str]) -> dict[str, Any]:
    """The ``ctl_request`` for a command and its positional arguments (ValueError if wrong)."""
    request: dict[str, Any] = {"v": 1, "cmd": cmd}
    if cmd == "step":
        if len(args) > 1:
            raise ValueError("step takes at most one argument, N")
        if args:
            request["n"] = int(args[0])
    elif cmd == "set":
        if len(args) != 2:
            raise ValueError("set takes two arguments: PARAM VALUE")
        request["param"], request["value"] = args[0], parse_value(args[1])
    elif args:
        raise ValueError(f"{cmd} takes no arguments")
    return request


def format_status(status: dict[str, Any]) -> str:
    """Aligned ``name: value`` lines, the most useful first."""
    first = ("sim", "tick", "time", "mode", "running", "paused", "alive", "agents", "joined",
             "dead", "cycles", "cycle_rate", "cycle", "deadline_misses", "lockstep_timeouts",
             "rejected")
    status = dict(status)
    params = status.pop("params", None)
    names = [n for n in first if n in status] + sorted(set(status) - set(first))
    width = max((len(n) for n in names), default=0)
    lines = []
    for name in names:
        value = status[name]
        if isinstance(value, float):
            value = f"{value:.6g}"
        lines.append(f"{name.rjust(width)}: {value}")
    if isinstance(params, dict) and params:
        lines.append(f"{'params'.rjust(width)}: {len(params)} settable (shoal ctl set NAME VALUE)")
        for name in sorted(params):
            lines.append(f"{'':>{width}}  {name} = {params[name]}")
    return "\n".join(lines)


def query(session: zenoh.Session, sim: str, request: dict[str, Any],
          timeout: float) -> dict[str, Any] | None:
    """Send one ctl request; the decoded reply, or None when no world answered."""
    payload = protocol.encode("ctl_request", request)
    for reply in session.get(keys.ctl(sim), payload=payload, timeout=timeout):
        if reply.ok is not None:
            return protocol.decode("ctl_reply", reply.ok.payload.to_bytes())
        return {"v": 1, "ok": False, "error": reply.err.payload.to_string()}
    return None


def close_quietly(session: zenoh.Session) -> None:
    """Close the session; a close that fails is one line on stderr, not a traceback.

    It times out on a loaded machine or when the world goes away mid-close; the command's
    outcome stands either way.
    """
    try:
        session.close()
    except zenoh.ZError as exc:
        print(f"shoal ctl: closing the Zenoh session did not finish cleanly ({exc}); the "
              "command's outcome is not affected", file=sys.stderr)


def main(cmd: str, args: list[str], *, sim: str, config: zenoh.Config,
         timeout: float = 5.0) -> int:
    """Run one ``shoal ctl`` command; print the outcome; return the exit code."""
    try:
        request = build_request(cmd, args)
        protocol.validate("ctl_request", request)
    except (ValueError, protocol.ProtocolError) as exc:
        print(f"shoal ctl {cmd}: {exc}", file=sys.stderr)
        return 2
    from shoal.bus.net import NetworkError, open_session

    try:
        session = open_session(config)
    except NetworkError as exc:
        print(f"shoal ctl: {exc}", file=sys.stderr)
        return 2
    try:
        reply = query(session, sim, request, timeout)
    finally:
        close_quietly(session)
    if reply is None:
        print(f"shoal ctl: no world answered on {keys.ctl(sim)} within {timeout:g} s (a "
              "secured run answers only the operator: --config credentials/"
              f"{sim}/config/operator.json5, docs/security.md)", file=sys.stderr)
        return EXIT_NO_WORLD
    if reply.get("status"):
        print(format_status(reply["status"]))
    if not reply["ok"]:
        print(f"shoal ctl {cmd}: refused: {reply.get('error', 'no reason given')}",
              file=sys.stderr)
        return EXIT_REFUSED
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal ctl``."""
    from shoal.argtypes import seconds
    from shoal.bus import flags

    p = subparsers.add_parser(
        "ctl", help="pause, resume, step, stop or inspect a running world",
        description="Drive a running world through world/ctl: status, start (the go of a "
                    "world started with --wait-go), pause, resume, "
                    "step [N] (while paused), stop, set PARAM VALUE.")
    p.add_argument("cmd", choices=("status", "start", "pause", "resume", "step", "stop", "set"))
    p.add_argument("args", nargs="*", help="N for step; PARAM VALUE for set")
    p.add_argument("--sim", default=None,
                   help="simulation name (default: the only live `shoal run` on this machine, "
                        "else $SHOAL_SIM or the default scenario's name)")
    p.add_argument("--timeout", type=seconds(0.0, open_low=True), default=5.0, metavar="S")
    flags.add_network_arguments(p)
    p.set_defaults(func=_run_cli)
    return p


def _run_cli(args: argparse.Namespace) -> int:
    from shoal.bus import net
    from shoal.runstate import live_runs

    sim = args.sim
    if sim is None and not args.connect:  # as shoal kill: the only live run on this machine
        runs = live_runs()
        if len(runs) > 1:
            names = ", ".join(f"{r.sim} ({r.run_id})" for r in runs)
            print(f"shoal ctl: several runs are live ({names}); pick one with --sim",
                  file=sys.stderr)
            return 2
        sim = runs[0].sim if runs else None
    if sim is None:
        sim = net.default_sim()
    args.sim = sim  # the session connects to this sim's world (its run-state endpoint)
    return main(args.cmd, args.args, sim=sim, config=net.config_from_args(args),
                timeout=args.timeout)
