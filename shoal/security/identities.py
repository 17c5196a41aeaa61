"""Who is on a secured bus: one identity per process, named as Zenoh sees it.

The name is the Zenoh user name (``transport.auth.usrpwd.user``) or the common name of the
process's certificate (mTLS); access control matches its subjects on exactly that name. The
world, the router and the analyzer are the *services*: they listen, so they hold every
identity's password (usrpwd) and enforce the rules. The operator is whoever drives the run
(``shoal run``'s launcher, ``shoal ctl``). Each agent slot has its own identity, so that a
credential names one slot and no other.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

SERVICES = ("world", "router", "analyzer")
"""The processes that listen and enforce access control."""
OPERATOR = "operator"
AGENT_PREFIX = "agent-"
_AGENT = re.compile(r"^agent-(0|[1-9][0-9]*)$")


@dataclass(frozen=True)
class Identity:
    """One process's identity: its name, its role and, for an agent, its slot id."""

    name: str
    role: str  # "world", "router", "analyzer", "operator" or "agent"
    agent_id: int | None = None

    @property
    def listens(self) -> bool:
        """Whether the process accepts connections (and so must check everyone's credentials)."""
        return self.role in SERVICES


def agent_name(agent_id: int) -> str:
    """The identity name of agent slot ``agent_id``: ``agent-<id>``."""
    return f"{AGENT_PREFIX}{agent_id}"


def all_identities(n_agents: int) -> list[Identity]:
    """The services, the operator and ``agent-0`` .. ``agent-<n-1>``, in that order."""
    people = [Identity(name, name) for name in SERVICES]
    people.append(Identity(OPERATOR, OPERATOR))
    people += [Identity(agent_name(i), "agent", i) for i in range(n_agents)]
    return people


def parse_name(name: str, n_agents: int) -> Identity:
    """The identity called ``name`` among a run of ``n_agents``; ValueError naming the choices."""
    if name in SERVICES or name == OPERATOR:
        return Identity(name, name)
    match = _AGENT.match(name)
    if match and int(match.group(1)) < n_agents:
        return Identity(name, "agent", int(match.group(1)))
    last = f", agent-0 .. agent-{n_agents - 1}" if n_agents else ""
    raise ValueError(f"no identity {name!r}: expected one of {', '.join(SERVICES)}, "
                     f"{OPERATOR}{last}")
