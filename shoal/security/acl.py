"""The access-control rules every service enforces: what each identity may do on the bus.

Zenoh checks access control on the **receiving** side of each link, per remote identity, and
only where a process carries the rules: so the world, the router, the analyzer and the hub (the
processes agents connect to) all carry the same rules, and agents do not listen at all (no one
can reach an agent except through a service). In the hub layout every process is a client of
the hub, so the hub alone sees each identity on its link and enforces the rules for all.
Everything not allowed is denied (``default_permission: deny``); a deny rule wins over an
allow rule (Zenoh's order).

Agent ``N`` (protocol/SPEC.md §3 keys, under ``shoal/<sim>/``) may

- put only ``act/N``, ``tx/N``, ``eval/N``; declare only the liveliness token ``alive/N``;
- subscribe only to its own ``sense/N``, ``rx/N``, ``error/N`` and the public streams
  (:data:`PUBLIC`); query ``sense/N`` and the public queryables (:data:`PUBLIC_QUERIES`);
- follow the world's token ``world/alive`` (liveliness subscriber and query);

and the services send it (egress) only those same streams and replies, so a subscription that
slipped through would still carry nothing of another agent. A subscription is checked as a
whole: ``sense/*`` is not inside ``sense/3``, so it is refused, not narrowed.

``world/ctl`` (pause, stop, set) may be queried by the operator, by the analyzer (its
readiness probe asks ``status``) and by the hub (it carries its clients' queries, checked at the
hub); the router may not, nor any agent. A process carrying several agents (``agents-A-B``)
has the rules of each of its slots, and no other. The services and the
operator may otherwise do anything under ``shoal/<sim>/``. Rules are matched on the user name
(usrpwd) or the certificate's common name (mTLS): :mod:`.identities` names them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from shoal.security.identities import OPERATOR, SERVICES, Identity

PUBLIC = ("world/clock", "world/state", "world/events", "metrics", "router/links",
          "router/events")
"""Streams every agent may read (protocol/SPEC.md §3: published to everyone)."""
PUBLIC_QUERIES = ("world/join", "world/terrain", "router/stats")
"""Queryables every agent may ask (``world/ctl`` is not among them)."""
OWN_PUTS = ("act", "tx", "eval")
OWN_READS = ("sense", "rx", "error")
DECLARATIONS = ["declare_subscriber", "declare_queryable", "liveliness_token",
                "declare_liveliness_subscriber", "liveliness_query"]
ALL_MESSAGES = ["put", "delete", "query", "reply", *DECLARATIONS]
CTL_CALLERS = (OPERATOR, "analyzer", "hub")
"""Who may query ``world/ctl``: the operator, the analyzer, and the hub, which only carries
the queries of its clients after checking them itself (the world sees the hub's link only)."""


def _rule(rule_id: str, messages: list[str], flows: list[str], keys: list[str],
          permission: str = "allow") -> dict[str, Any]:
    return {"id": rule_id, "messages": messages, "flows": flows, "permission": permission,
            "key_exprs": keys}


def _subject(identity: Identity, mtls: bool,
             common_names: Mapping[str, str] | None = None) -> dict[str, Any]:
    if not mtls:
        return {"id": identity.name, "usernames": [identity.name]}
    return {"id": identity.name,
            "cert_common_names": [(common_names or {}).get(identity.name, identity.name)]}


def agent_rules(root: str, agent_id: int) -> list[dict[str, Any]]:
    """The rules only agent ``agent_id`` has (its own keys), ids prefixed ``agent-<id>/``."""
    n = agent_id
    own_reads = [f"{root}/{s}/{n}" for s in OWN_READS]
    name = f"agent-{n}"
    return [
        _rule(f"{name}/put", ["put"], ["ingress"], [f"{root}/{s}/{n}" for s in OWN_PUTS]),
        _rule(f"{name}/token", ["liveliness_token"], ["ingress"], [f"{root}/alive/{n}"]),
        _rule(f"{name}/subscribe", ["declare_subscriber"], ["ingress"], own_reads),
        _rule(f"{name}/query", ["query"], ["ingress"], [f"{root}/sense/{n}"]),
        _rule(f"{name}/receive", ["put"], ["egress"], own_reads),
        _rule(f"{name}/replies", ["reply"], ["egress"], [f"{root}/sense/{n}"]),
    ]


def shared_agent_rules(root: str) -> list[dict[str, Any]]:
    """The rules every agent has: public streams and queryables, the world's token."""
    public = [f"{root}/{k}" for k in PUBLIC]
    queries = [f"{root}/{k}" for k in PUBLIC_QUERIES]
    world_alive = [f"{root}/world/alive"]
    return [
        _rule("agents/public-subscribe", ["declare_subscriber"], ["ingress"], public),
        _rule("agents/public-receive", ["put"], ["egress"], public),
        _rule("agents/public-query", ["query"], ["ingress"], queries),
        _rule("agents/public-replies", ["reply"], ["egress"], queries),
        _rule("agents/world-alive", ["declare_liveliness_subscriber", "liveliness_query"],
              ["ingress"], world_alive),
        # what the services declare to an agent (their act/*, tx/*, eval/* subscribers, their
        # queryables, world/alive): declarations carry no data
        _rule("agents/declarations", list(DECLARATIONS), ["egress"], [f"{root}/**"]),
    ]


def access_control(sim: str, identities: list[Identity], *, mtls: bool,
                   service_zids: Mapping[str, str] | None = None,
                   common_names: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The ``access_control`` section of a service's Zenoh configuration for ``sim``.

    ``service_zids`` (usrpwd only: the Zenoh ids pinned in the services' configs) names the
    services on the links a service *opened* itself: a password proves the opener to the
    acceptor, never the other way, so on its own outgoing links a service sees no user name.
    The hub's id is a subject of its own: it may carry the operator's ``world/ctl`` queries.
    ``common_names`` (mTLS): each identity's current certificate name, when not its own name
    (a re-issued certificate: the old one then matches no subject, so it is revoked).
    """
    root = f"shoal/{sim}"
    everything = [f"{root}/**"]
    rules = [
        _rule("trusted", list(ALL_MESSAGES), ["ingress", "egress"], everything),
        _rule("no-ctl", ["query"], ["ingress"], [f"{root}/world/ctl"], permission="deny"),
        *shared_agent_rules(root),
    ]
    subjects = [_subject(who, mtls, common_names) for who in identities]
    trusted = [who.name for who in identities if who.role in SERVICES or who.role == OPERATOR]
    policies = [{"id": "trusted", "rules": ["trusted"], "subjects": list(trusted)}]
    zids = dict(service_zids or {})
    if zids.get("hub"):
        subjects.append({"id": "hub-session", "zids": [zids.pop("hub")]})
        policies[0]["subjects"].append("hub-session")
    if zids:
        subjects.append({"id": "service-sessions", "zids": sorted(zids.values())})
        policies[0]["subjects"].append("service-sessions")
        trusted.append("service-sessions")
    barred = [name for name in trusted if name not in CTL_CALLERS]
    if barred:
        policies.append({"id": "no-ctl", "rules": ["no-ctl"], "subjects": barred})
    agents = [who for who in identities if who.role == "agent"]
    if agents:
        shared = [r["id"] for r in shared_agent_rules(root)]
        policies.append({"id": "agents", "rules": shared, "subjects": [a.name for a in agents]})
    own: dict[int, list[dict[str, Any]]] = {}
    for agent in agents:  # an agent host (agents-A-B) has the rules of each of its slots
        for n in agent.ids:
            own.setdefault(n, agent_rules(root, n))
        policies.append({"id": agent.name, "subjects": [agent.name],
                         "rules": [r["id"] for n in agent.ids for r in own[n]]})
    rules += [rule for n in sorted(own) for rule in own[n]]
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
