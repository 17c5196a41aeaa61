"""``shoal kill ID [ID ...]``: kill the process of running agents (fault injection by hand).

The pids come from the run-state file that ``shoal run`` keeps (:mod:`shoal.runstate`), so this
works for runs started by a launcher on this machine. ``--sim`` picks the run; without it, the
only live run on this machine, or the default scenario's. The default signal is SIGKILL (the
agent gets no chance to say goodbye: the world sees its liveliness token go within a few ms and
marks it dead within one cycle); ``--signal TERM`` asks it to stop cleanly instead. A process
that hosts several agents takes all of them down; the command says which.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path
from typing import Any

from shoal import net
from shoal.runstate import RunState, pid_alive, read_run_state, run_dir

SIGNALS = {"KILL": signal.SIGKILL, "TERM": signal.SIGTERM, "INT": signal.SIGINT}


def live_runs() -> list[RunState]:
    """Every live launcher's run-state on this machine (for this user)."""
    probe = run_dir("x")
    pattern = probe.name[: -len("x")] + "*"
    states = []
    for path in sorted(Path(probe.parent).glob(f"{pattern}/run.json")):
        sim = path.parent.name[len(pattern) - 1:]
        state = read_run_state(sim)
        if state is not None:
            states.append(state)
    return states


def find_run(sim: str | None) -> RunState | None:
    if sim is not None:
        return read_run_state(sim)
    runs = live_runs()
    if len(runs) == 1:
        return runs[0]
    return read_run_state(net.default_sim()) if not runs else None


def main(ids: list[int], *, sim: str | None = None, signame: str = "KILL") -> int:
    state = find_run(sim)
    if state is None:
        if sim is None and len(live_runs()) > 1:
            names = ", ".join(r.sim for r in live_runs())
            print(f"shoal kill: several runs are live ({names}); pick one with --sim",
                  file=sys.stderr)
        else:
            print(f"shoal kill: no running `shoal run` found for sim {sim or '(any)'} on this "
                  "machine", file=sys.stderr)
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
    p.add_argument("ids", nargs="+", type=int, metavar="ID", help="agent ids")
    p.add_argument("--sim", default=None,
                   help="the run's simulation name (default: the only live run)")
    p.add_argument("--signal", choices=sorted(SIGNALS), default="KILL",
                   help="signal to send (default KILL)")
    p.set_defaults(func=lambda a: main(a.ids, sim=a.sim, signame=a.signal))
    return p
