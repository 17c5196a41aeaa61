"""Who is on a secured bus: one identity per process, named as Zenoh sees it.

The name is the Zenoh user name (``transport.auth.usrpwd.user``) or the common name of the
process's certificate (mTLS); access control matches its subjects on exactly that name. The
world, the router, the analyzer and the hub are the *services*: they listen, so they hold every
identity's password (usrpwd) and enforce the rules. The operator is whoever drives the run
(``shoal run``'s launcher, ``shoal ctl``). Each agent slot has its own identity, so that a
credential names one slot and no other. A process that carries several agents
(``--per-process``) has one Zenoh session, so one identity: ``agents-A-B``, allowed exactly
what its slots ``A`` .. ``B`` are allowed together, and nothing of any other slot.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

SERVICES = ("world", "router", "analyzer", "hub")
"""The processes that listen and enforce access control (the hub only in the hub layout)."""
OPERATOR = "operator"
AGENT_PREFIX = "agent-"
HOST_PREFIX = "agents-"
_AGENT = re.compile(r"^agent-(0|[1-9][0-9]*)$")
_HOST = re.compile(r"^agents-(0|[1-9][0-9]*)-([1-9][0-9]*)$")


@dataclass(frozen=True)
class Identity:
    """One process's identity: its name, its role and, for an agent process, its slot ids.

    Role ``"agent"`` is a process that carries agents: ``agent-N`` one slot, ``agents-A-B``
    (an agent host of ``shoal run --per-process``) the consecutive slots ``A`` .. ``B``.
    """

    name: str
    role: str  # "world", "router", "analyzer", "hub", "operator" or "agent"
    ids: tuple[int, ...] = ()

    @property
    def listens(self) -> bool:
        """Whether the process accepts connections (and so must check everyone's credentials)."""
        return self.role in SERVICES


def agent_name(agent_id: int) -> str:
    """The identity name of agent slot ``agent_id``: ``agent-<id>``."""
    return f"{AGENT_PREFIX}{agent_id}"


def host_name(ids: tuple[int, ...] | list[int]) -> str:
    """The identity of a process carrying the consecutive slots ``ids``.

    ``agent-N`` for one slot, ``agents-<first>-<last>`` for several (the launcher names the
    process the same).
    """
    if len(ids) == 1:
        return agent_name(ids[0])
    return f"{HOST_PREFIX}{ids[0]}-{ids[-1]}"


def host_chunks(groups: Iterable[tuple[list[int], int]]) -> list[tuple[int, ...]]:
    """The slots of each agent process: every ``(ids, per)`` cut into runs of ``per``.

    ``ids`` are one scenario group's slot ids, ``per`` how many one process carries (what
    ``shoal run --per-process`` does to each group; 1 for a group that runs a command).
    """
    chunks = []
    for ids, per in groups:
        per = max(1, int(per))
        chunks += [tuple(ids[k:k + per]) for k in range(0, len(ids), per)]
    return chunks


def agent_processes(scenario: Any, per_process: int) -> list[tuple[int, ...]]:
    """The slots of each agent process of a run of ``scenario`` (``shoal run --per-process``).

    Every group's ids in runs of ``per_process``; a group that runs its own command has one
    process per agent.
    """
    return host_chunks((list(g.ids), 1 if g.command else per_process) for g in scenario.agents)


def all_identities(n_agents: int, hosts: Iterable[tuple[int, ...]] = ()) -> list[Identity]:
    """The services, the operator, ``agent-0`` .. ``agent-<n-1>``, then the agent hosts.

    ``hosts``: the slots of each agent process; those of several slots get an identity each
    (every slot keeps its own identity beside its host's).
    """
    people = [Identity(name, name) for name in SERVICES]
    people.append(Identity(OPERATOR, OPERATOR))
    people += [Identity(agent_name(i), "agent", (i,)) for i in range(n_agents)]
    people += [Identity(host_name(ids), "agent", tuple(ids)) for ids in hosts if len(ids) > 1]
    return people


def parse_name(name: str, n_agents: int) -> Identity:
    """The identity called ``name`` among a run of ``n_agents``; ValueError naming the choices."""
    if name in SERVICES or name == OPERATOR:
        return Identity(name, name)
    match = _AGENT.match(name)
    if match and int(match.group(1)) < n_agents:
        return Identity(name, "agent", (int(match.group(1)),))
    match = _HOST.match(name)
    if match and int(match.group(1)) < int(match.group(2)) < n_agents:
        return Identity(name, "agent", tuple(range(int(match.group(1)),
                                                   int(match.group(2)) + 1)))
    last = (f", agent-0 .. agent-{n_agents - 1}, agents-A-B (a host of slots A..B)"
            if n_agents else "")
    raise ValueError(f"no identity {name!r}: expected one of {', '.join(SERVICES)}, "
                     f"{OPERATOR}{last}")
