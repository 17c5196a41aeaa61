"""``shoal secure SCENARIO``: write the credentials and Zenoh configs of a secured run.

One identity per process (world, router, analyzer, hub, operator, ``agent-0`` .., and with
``--per-process K`` an ``agents-A-B`` per agent process of several slots), each with a
password or (``--mtls``) a certificate of a private CA, and one Zenoh config per process: the
services' configs carry the access-control rules (:mod:`shoal.security.acl`), the agents' their
own credential only. ``shoal run --secure`` uses the folder (and makes it when it is missing);
any process started by hand takes its file with ``--config``. ``--rotate NAME`` gives one
identity a new credential; ``--force`` replaces every one. docs/security.md has the details.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from shoal.argtypes import add_scenario_arguments, count


def main(args: argparse.Namespace) -> int:
    from shoal.errors import ShoalError
    from shoal.preflight import check_scenario
    from shoal.security import store

    try:
        scenario = check_scenario(args.scenario).scenario
        sim = args.sim or scenario.simulation.name
        from shoal.bus.net import check_sim_name

        check_sim_name(sim)
        folder = Path(args.out) if args.out else store.default_folder(sim)
        if args.rotate:
            creds = store.load(folder)
            if creds.sim != sim:
                raise store.CredentialsError(f"{creds.folder}: made for sim {creds.sim!r}, "
                                             f"not {sim!r}")
            names = store.rotate(creds, args.rotate, days=args.days)
            print(f"shoal secure: new {'certificate' if creds.mtls else 'password'} for "
                  f"{', '.join(names)} in {creds.folder}")
            print("restart the world, router, analyzer and hub (they read credentials at "
                  "start)" + ("; the old certificates, still signed by the CA, are then "
                              "allowed nothing (the rules name only the new ones)"
                              if creds.mtls else ""))
            return 0
        from shoal.security.identities import agent_processes

        creds = store.create(folder, sim, scenario.num_agents, mtls=args.mtls,
                             hosts=args.host, days=args.days, force=args.force,
                             groups=agent_processes(scenario, args.per_process))
    except ShoalError as exc:
        print(f"shoal secure: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"shoal secure: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    what = "certificates (mTLS)" if creds.mtls else "passwords (usrpwd)"
    hosts = [f"agents-{g[0]}-{g[-1]}" for g in creds.groups]
    print(f"shoal secure {scenario.label}: {what} for the world, router, analyzer, hub, "
          f"operator and {creds.agents} agents of sim {sim} in {creds.folder}"
          + (f", and {len(hosts)} agent hosts ({', '.join(hosts)})" if hosts else ""))
    print(f"  run it:      shoal run {args.scenario or ''} --secure"
          + (f" --credentials {creds.folder}" if args.out else ""))
    print(f"  by hand:     shoal world ... --config {creds.folder}/config/world.json5 "
          "(each process its own file)")
    print(f"  operator:    shoal ctl status --config {creds.folder}/config/operator.json5")
    print("  keep the folder out of version control and off shared disks: it holds secrets")
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal secure``."""
    p = subparsers.add_parser(
        "secure", help="write per-process credentials and access control for a scenario",
        description="Write a credentials folder for a scenario: one identity per process "
                    "(world, router, analyzer, hub, operator, agent-0 .., and with "
                    "--per-process K agents-A-B per agent process) with a Zenoh user and "
                    "password, or with --mtls a certificate of a new private CA, and one Zenoh "
                    "config per process. The world, router and analyzer enforce access "
                    "control: agent N may put only act/N, tx/N, eval/N, declare only alive/N "
                    "and read only its own sense/N, rx/N, error/N and the public streams; only "
                    "the operator may control the world; a peer without credentials cannot "
                    "connect. `shoal run --secure` uses the folder. docs/security.md.")
    add_scenario_arguments(p)
    p.add_argument("--out", metavar="DIR", default=None,
                   help="the credentials folder (default: credentials/<sim>)")
    p.add_argument("--mtls", action="store_true",
                   help="certificates and TLS links (encrypted) instead of user/password")
    p.add_argument("--host", action="append", default=[], metavar="HOST",
                   help="--mtls: a host name or IP the services are reached at, besides "
                        "localhost and 127.0.0.1 (repeatable)")
    p.add_argument("--days", type=count(1), default=365, metavar="N",
                   help="--mtls: days the certificates are valid (default 365)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing folder: every credential new (rotate them all)")
    p.add_argument("--rotate", action="append", default=[], metavar="NAME",
                   help="a new credential for one identity of an existing folder, e.g. "
                        "agent-3 or operator (repeatable)")
    p.add_argument("--per-process", type=count(1), default=1, metavar="K",
                   help="also an identity for each agent process of `shoal run --per-process K` "
                        "(agents-A-B: allowed what its slots A..B are, together)")
    p.add_argument("--sim", default=None, help="simulation name (default: the scenario's)")
    p.set_defaults(func=main)
    return p
