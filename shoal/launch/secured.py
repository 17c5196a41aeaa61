"""The launcher's side of ``--secure``, and the world's endpoints, which depend on it.

:mod:`shoal.security` makes and checks the credentials folder; here the launcher picks, for each
component it starts, the Zenoh config of that component's identity (docs/security.md): the world
then listens on ``tls/`` when the folder holds certificates, and the launcher's own session is
the operator's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from shoal.bus import net
from shoal.errors import ShoalError
from shoal.launch.options import RunOptions


def with_credentials(opts: RunOptions, network: net.NetworkOptions, sim: str,
                     scenario: Any) -> RunOptions:
    """``opts`` with the credentials of the run (made when the folder has none), checked.

    An agent process that carries several slots (``--per-process``) has an identity of its
    own, ``agents-A-B``, allowed exactly what its slots are: the folder gets it if it lacks it.
    """
    from shoal.security import store
    from shoal.security.identities import agent_processes

    creds = store.for_run(opts.credentials, sim, scenario.num_agents, mtls=opts.mtls,
                          groups=agent_processes(scenario, opts.per_process))
    check_endpoints(network, creds.scheme)
    return replace(opts, security=creds)


def world_listen(options: net.NetworkOptions, scheme: str = "tcp") -> list[str]:
    """The world's listen endpoints: ``--listen``, else port 0 (the kernel picks, at bind)."""
    if options.listen:
        return list(options.listen)
    return [f"{scheme}/{'0.0.0.0' if options.discover else net.LOOPBACK}:0"]


def world_network(network: net.NetworkOptions, opts: RunOptions,
                  sim: str) -> net.NetworkOptions:
    """The world's flags: its listen endpoints (``tls/`` with certificates) and its identity."""
    scheme = opts.security.scheme if opts.security is not None else "tcp"
    listen = tuple(world_listen(network, scheme))
    return identity_net(replace(network, sim=sim, listen=listen), opts, "world")


def identity_net(network: net.NetworkOptions, opts: RunOptions,
                 name: str | Sequence[int]) -> net.NetworkOptions:
    """``network`` with identity ``name``'s Zenoh config when secured.

    Slot ids name the identity of the agent process that carries them: ``agent-N`` or
    ``agents-A-B``.
    """
    if opts.security is None:
        return network
    from shoal.security.identities import host_name

    who = name if isinstance(name, str) else host_name(list(name))
    return replace(network, config=str(opts.security.config(who)))


def check_endpoints(network: net.NetworkOptions, scheme: str) -> None:
    """ShoalError for a ``--listen``/``--connect`` endpoint that bypasses a secured run's links.

    With certificates every link is TLS: a ``tcp/`` listener beside it would let a peer with no
    certificate connect (it could do nothing, but it is not what ``--secure`` promises).
    """
    for flag, endpoints in (("--listen", network.listen), ("--connect", network.connect)):
        for endpoint in endpoints:
            if not endpoint.startswith(f"{scheme}/"):
                raise ShoalError(f"{flag} {endpoint}: the credentials are "
                                 f"{'certificates' if scheme == 'tls' else 'passwords'}, so "
                                 f"every endpoint is {scheme}/HOST:PORT")
