"""The world's message loop in Rust, when it is built: the world's *front* Zenoh session.

At 1000 agents zenoh-python's per-call cost was most of the world's message loop: a
``Publisher.put`` per sense (1000 a cycle) and a channel take per act, beside packing whose
slicing into ``bytes`` objects only served those puts (docs/runtime.md, Performance). The
extension ``_native`` (``agents/rust/shoal-native``, PyO3, built by ``make rust``) puts a tick's
senses from the packed buffer of :func:`~shoal.world.runtime.sense_writer.packed_senses` in one
call with the GIL released, puts ``world/state``, ``world/clock`` and ``world/events`` on the
same path (so every per-tick stream leaves in the order the world puts it), and collects the
acts into one buffer that :meth:`~shoal.world.runtime.ingress.ActInbox.receive_packed` reads in
one pass. The model, the sensors, the packing and the step do not change, nor does a byte on
the wire.

The extension cannot share zenoh-python's session (it is a second compiled copy of Zenoh), so
it opens its own, and that session is the world's **front**: it opens with the world's own
configuration (:func:`front_config`: pinned id, mode, listen and connect endpoints, credentials,
TLS certificates, access-control rules, scouting), so agents, router and analyzer connect to it
and senses and acts go straight between it and them. The world's Python session, which carries
the low-rate traffic (the join, ctl, terrain and sense queryables, the liveliness tokens and
their subscriber, error replies), is an in-process Zenoh *client* of the front
(:func:`session_config`) through a private loopback listener of the front that only this
process uses; it keeps the world's credentials, so the front's access control admits it as the
world. A Zenoh peer (or router) routes for its clients, so what the Python session declares or
answers reaches every peer through the front, and the peers see one world, as before.

A world that is itself a Zenoh client (the hub layout, everything through a router) has no
front to attach to: both sessions are then clients of the hub with the world's configuration
(the Python session without the pinned id), and neither hops through the other.

Which path runs is said once at start-up. ``SHOAL_WORLD_LOOP`` chooses: ``auto`` (the default:
native when built, except on TLS links, else Python), ``native`` (an error if it is not built)
or ``python``. docs/runtime.md (Performance) has the same-run comparison behind the default.
"""

from __future__ import annotations

import json
import os
import threading
import time as wallclock
from dataclasses import dataclass
from typing import Any

import zenoh

from shoal.errors import ShoalError
from shoal.protocol import keys
from shoal.world.runtime.clock import LockstepGate
from shoal.world.runtime.ingress import ActInbox

CHOICES = ("auto", "native", "python")
DEFAULT = "auto"
ENV = "SHOAL_WORLD_LOOP"
NAMED = ("state", "clock", "events")
"""The world's fixed per-tick keys the link puts by index (:data:`STATE`, ...)."""
STATE, CLOCK, EVENTS = range(3)
ZENOH_DATA_QUEUE = 2  # batches: Zenoh's default transport/link/tx/queue/size/data
FRONT_DATA_QUEUE = 16  # batches: the most Zenoh allows, ~1 MB a link; only the front's
BIND_ATTEMPTS = 3  # tries at a free port for the private listener
WAKE_PERIOD = 0.2  # s: the longest a blocked wait goes without returning to Python (signals)


class NativeLoopError(ShoalError):
    """The native message loop was asked for and cannot run; the message says why."""


def load() -> tuple[Any | None, str]:
    """The extension module, or None and why it cannot be imported."""
    try:
        from shoal.world.runtime import _native
    except ImportError as exc:
        return None, f"not built ({exc}; `make rust` builds it)"
    return _native, ""


def choice() -> str:
    """The ``SHOAL_WORLD_LOOP`` setting, checked."""
    value = os.environ.get(ENV, DEFAULT).strip().lower() or DEFAULT
    if value not in CHOICES:
        raise NativeLoopError(f"{ENV}={value!r}: expected one of {', '.join(CHOICES)}")
    return value


def _listen_list(tree: dict[str, Any], mode: str) -> list[str]:
    """The listening endpoints of a configuration tree (either of Zenoh's two forms)."""
    listen = (tree.get("listen") or {}).get("endpoints") or []
    if isinstance(listen, dict):  # per-mode form {peer: [...], router: [...]}
        listen = listen.get(mode) or []
    return [str(e) for e in listen]


@dataclass
class Front:
    """The world's front session (the extension's) and how the world's Python session joins it.

    ``private`` is the loopback endpoint the front listens on for the world's own Python session
    only (None when the world is a Zenoh client: both sessions are then clients of the hub).
    """

    link: Any
    session_config: zenoh.Config
    private: str | None
    note: str

    def endpoints(self, config: zenoh.Config) -> list[str]:
        """Where the world listens as peers see it: the front's bound endpoints, not ``private``.

        Read from the front's admin space when :func:`shoal.bus.net.report_bound_ports` enabled
        it (an endpoint with port 0), else the configured endpoints.
        """
        admin = None
        if json.loads(config.get_json("adminspace/enabled") or "false"):
            admin = self.link.admin()
        if admin:
            try:
                found = [str(x) for x in json.loads(admin).get("locators") or []]
            except (ValueError, AttributeError):
                found = []
        else:
            tree = json.loads(str(config))
            found = _listen_list(tree, tree.get("mode") or "peer")
        return [e for e in found if e != self.private]


def front_config(config: zenoh.Config, private: str | None) -> str:
    """The front session's configuration (JSON): the world's own, plus the private listener.

    Everything peers see of the world stays: its pinned Zenoh id, mode, listening and connect
    endpoints, credentials, TLS certificates, access-control rules and scouting.
    """
    tree = json.loads(str(config))
    if private is not None:
        mode = tree.get("mode") or "peer"
        listen = tree.setdefault("listen", {}).get("endpoints") or []
        if isinstance(listen, dict):
            listen = {**listen, mode: [*(listen.get(mode) or []), private]}
        else:
            listen = [*listen, private]
        tree["listen"]["endpoints"] = listen
    # its own queue only (nothing on the wire): a tick's 1000 senses are put faster than a
    # link's tx thread writes them, and with Zenoh's default two batches of data queue the
    # rest of the burst waited in CongestionControl.BLOCK for that thread to be scheduled
    queue = (tree.setdefault("transport", {}).setdefault("link", {}).setdefault("tx", {})
             .setdefault("queue", {}).setdefault("size", {}))
    if queue.get("data", ZENOH_DATA_QUEUE) == ZENOH_DATA_QUEUE:
        queue["data"] = FRONT_DATA_QUEUE
    return json.dumps(tree)


def session_config(config: zenoh.Config, private: str | None) -> zenoh.Config:
    """The world's Python session's configuration: a Zenoh client of its own front.

    It keeps the world's credentials (its user name and password, or its TLS certificate), so
    the front's access control admits that link as the world's own identity, which its rules
    trust (``shoal.security.acl``: a service may do anything under ``shoal/<sim>/``). It drops
    the pinned Zenoh id (the front's: two sessions cannot share one) and the admin space. With
    a ``private`` endpoint it connects only there and drops its listeners, scouting, gossip and
    access control: its one link is to the front in the same process, which checks that link,
    and every link to another process is the front's. Without one (the world is itself a Zenoh
    client) it is a second client of the same hub, with the world's rules.
    """
    tree = json.loads(str(config))
    tree.pop("id", None)
    tree.pop("adminspace", None)
    tree.pop("plugins", None)
    tree["mode"] = "client"
    if private is not None:
        tree["listen"] = {"endpoints": []}
        tree["connect"] = {**(tree.get("connect") or {}), "endpoints": [private]}
        tree.setdefault("scouting", {})
        tree["scouting"]["multicast"] = {"enabled": False}
        tree["scouting"]["gossip"] = {"enabled": False}
        tree["access_control"] = {"enabled": False}
    return zenoh.Config.from_json5(json.dumps(tree))


def private_endpoint(config: zenoh.Config) -> str:
    """A loopback endpoint for the front's private listener, on a port free now."""
    from shoal.bus import net

    return f"{net.link_scheme(config)}/{net.LOOPBACK}:{net.free_port()}"


def open_front(config: zenoh.Config, sim: str, n_agents: int) -> tuple[Front | None, str]:
    """The world's native front (None: the Python path) and a line saying which path runs.

    The world prints that line once, after the one saying where it listens.
    """
    from shoal.bus import net

    wanted = choice()
    module, why = (load() if wanted != "python"
                   else (None, f"off: {ENV}=native or auto turns it on"))
    if module is not None and wanted == "auto" and net.link_scheme(config) == "tls":
        module, why = None, (f"not chosen by {ENV}=auto on TLS links: its TLS stack crashed "
                             f"once in the test suite, not understood yet; {ENV}=native forces it")
    if module is None:
        if wanted == "native":
            raise NativeLoopError(f"{ENV}={wanted}: the native message loop is {why}")
        return None, f"message loop in Python (the native one is {why})"
    client = (json.loads(config.get_json("mode")) or "peer") == "client"
    root = keys.prefix(sim)
    for attempt in range(BIND_ATTEMPTS):
        private = None if client else private_endpoint(config)
        try:
            link = module.WorldLink(front_config(config, private), root, n_agents,
                                    [f"{root}/world/{name}" for name in NAMED],
                                    keys.act_wake(sim), acts=True)
            break
        except (RuntimeError, ValueError) as exc:
            # the private port was free when picked; another process may have bound it since
            taken = private is not None and f":{private.rpartition(':')[2]}:" in f"{exc}:"
            if not taken or attempt + 1 == BIND_ATTEMPTS:
                raise NativeLoopError(f"native message loop: {exc}") from exc
    where = ("a second Zenoh client of the hub beside the world's Python session" if client
             else f"the world's Python session its client through {private}")
    note = f"message loop native (shoal.world.runtime._native: the world's front session, {where})"
    return Front(link, session_config(config, private), private, note), note


def open_session(config: zenoh.Config, front: Front | None) -> zenoh.Session:
    """The world's Python session: its front's client, or the world's own without a front.

    A failure closes the front and says what could not open (an endpoint in use, say).
    """
    from shoal.bus import net

    try:
        return zenoh.open(front.session_config if front is not None else config)
    except BaseException as exc:
        if front is not None:
            front.link.close()
        if isinstance(exc, zenoh.ZError):
            raise net.NetworkError(f"cannot open the world's Zenoh session: {exc}") from exc
        raise


class NativeActs:
    """The act intake of the native link: the twin of :class:`~.lockstep.ActQueue`."""

    declared: tuple[Any, ...] = ()  # the link owns its subscriber

    def __init__(self, link: Any, inbox: ActInbox, gate: LockstepGate,
                 stop_event: threading.Event) -> None:
        from shoal.world.runtime.lockstep import LONG_WAIT, SPIN_WAIT

        self.link, self.inbox, self.gate, self.stop_event = link, inbox, gate, stop_event
        self._spin, self._long = SPIN_WAIT, LONG_WAIT
        self.poll = True  # poll before blocking: the last wait was short (LONG_WAIT)

    def wake(self) -> None:
        """End a blocked drain now (a death or a stop)."""
        self.link.wake()

    def drain(self, deadline: float | None) -> None:
        """Handle queued acts; with ``deadline``, block until the gate is done or it passes.

        The same steps as :meth:`.lockstep.ActQueue.drain`: whatever is queued goes to the
        inbox as one batch, then the gate is asked, and the wait goes on if need be.
        """
        link, inbox, gate, stop_event = self.link, self.inbox, self.gate, self.stop_event
        began = wallclock.perf_counter()
        spin = self._spin if deadline is not None and self.poll else 0.0
        while True:
            now = wallclock.perf_counter()
            wait = 0.0 if deadline is None else min(max(deadline - now, 0.0), WAKE_PERIOD)
            batch = link.take_acts(wait, max(began + spin - now, 0.0))
            if batch is not None:
                inbox.receive_packed(*batch)
                if deadline is None:
                    continue
            if deadline is None or gate.done() or stop_event.is_set():
                break
            if wallclock.perf_counter() >= deadline:
                break
        if deadline is not None:
            self.poll = wallclock.perf_counter() - began <= self._long

    def close(self) -> None:
        """Nothing of its own to stop (the link is closed with the outbox)."""
