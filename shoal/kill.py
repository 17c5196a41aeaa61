"""``shoal kill ID [ID ...]``: kill the process of running agents (fault injection by hand).

The pids come from the run-state file that ``shoal run`` keeps (:mod:`shoal.runstate`), so this
works for runs started by a launcher on this machine. ``--sim`` picks the run (the newest live
run of that sim); without it, the only live run on this machine. The default signal is SIGKILL (the
agent gets no chance to say goodbye: the world sees its liveliness token go within a few ms and
marks it dead within one cycle); ``--signal TERM`` asks it to stop cleanly instead. A process
that hosts several agents takes all of them down; the command says which. ``shoal run`` reports
the deaths (``agent 2 died: its process was killed from outside the launcher``).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from typing import Any

from shoal.argtypes import AGENT_ID
from shoal.runstate import pick_run, pid_alive

SIGNALS = {"KILL": signal.SIGKILL, "TERM": signal.SIGTERM, "INT": signal.SIGINT}


def main(ids: list[int], *, sim: str | None = None, signame: str = "KILL") -> int:
    state, why = pick_run(sim)
    if state is None:
        print(f"shoal kill: {why}", file=sys.stderr)
        return 1
    code = 0
    done: set[int] = set()
    for agent_id in ids:
        pid = state.agents.get(agent_id)
        if pid is None:
            print(f"shoal kill: sim {state.sim} has no agent {agent_id} (ids "
                  f"{min(state.agents, default=0)}..{max(state.agents, default=-1)})",
                  file=sys.stderr)
            code = 1
            continue
        if pid in done:
            continue
        hosted = sorted(i for i, p in state.agents.items() if p == pid)
        if not pid_alive(pid):
            print(f"shoal kill: agent {agent_id} (pid {pid}) is not running", file=sys.stderr)
            code = 1
            continue
        os.kill(pid, SIGNALS[signame])
        done.add(pid)
        also = f" (hosting agents {', '.join(map(str, hosted))})" if len(hosted) > 1 else ""
        print(f"sent SIG{signame} to agent {agent_id}'s process {pid}{also}", flush=True)
    return code


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal kill``."""
    p = subparsers.add_parser(
        "kill", help="kill a running agent's process (fault injection)",
        description="Kill the processes of agents of a run started by `shoal run` on this "
                    "machine (pids from its run-state file).")
    p.add_argument("ids", nargs="+", type=AGENT_ID, metavar="ID", help="agent ids")
    p.add_argument("--sim", default=None,
                   help="the run's simulation name (default: the only live run)")
    p.add_argument("--signal", choices=sorted(SIGNALS), default="KILL",
                   help="signal to send (default KILL)")
    p.set_defaults(func=lambda a: main(a.ids, sim=a.sim, signame=a.signal))
    return p
