"""The launcher's start-up: nothing ticks until every component has said it is ready.

1. The world starts with ``--wait-go`` (and, unless ``--listen`` says otherwise, on port 0:
   the kernel picks its port when Zenoh binds it, so two runs never race for one). Its first
   stdout line says where it listens; until then it is building the model and compiling its
   kernels (the slow part on a cold numba cache), which the progress line says.
2. Router, analyzer and agents start, all connected to that endpoint. Each reports readiness:
   the router and analyzer print a line once they are up (terrain fetched, kernels compiled,
   routed to by the world), agents join the world (the world's ``ctl status`` counts them).
3. Only then the launcher sends ``ctl start``: the world's join timeout and its clock start
   now, so no tick passes on an empty sea however long the warm-up took.

A component that exits during start-up fails the run at once (within a poll, 50 ms): the
launcher names it and quotes the last lines of its stderr.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Sequence
from typing import Any

from shoal.launch.procs import Component
from shoal.world.runtime.priority import REFUSED

READY_MARKERS = {"router": b": channel ", "analyzer": b": ready", "agent": b") joined "}
"""What the router, the analyzer and a Python or Rust agent host print once they are up (an agent
host once every behaviour it hosts has joined and been set up)."""
LISTENING = re.compile(rb": listening on (\S+)")
COLD_HINT_AFTER = 5.0  # s: when waiting for the world, say why it may take a while


class StartupFailed(Exception):
    """A component exited (or the launcher was stopped) before the run could start."""

    def __init__(self, component: Component | None, message: str) -> None:
        super().__init__(message)
        self.component = component


def first_dead(components: Sequence[Component]) -> Component | None:
    """The first component that has exited, if any."""
    return next((c for c in components if c.poll() is not None), None)


def loopback_endpoint(locators: list[str]) -> str:
    """The endpoint other processes on this machine connect to, from the world's locators."""
    for loc in locators:
        if "/127.0.0.1:" in loc or "/[::1]:" in loc:
            return loc
    first = locators[0]
    for any_host in ("0.0.0.0", "[::]"):
        first = first.replace(f"/{any_host}:", "/127.0.0.1:")
    return first


def wait_world_endpoint(world: Component, stopped: Callable[[], bool],
                        show: Callable[[str], None],
                        say: Callable[[str], None] | None = None) -> str:
    """Wait for the world's ``listening on`` line; the endpoint to connect to.

    ``say`` gets the world's notes that came with it (:func:`world_notes`).
    """
    t0 = time.monotonic()
    while not stopped():
        try:
            match = LISTENING.search(world.out_path.read_bytes())
        except OSError:
            match = None
        if match:
            for line in world_notes(world) if say is not None else ():
                say(line)
            return loopback_endpoint(match.group(1).decode().split())
        if world.poll() is not None:
            raise StartupFailed(world, "the world exited during start-up")
        waited = time.monotonic() - t0
        hint = " (first run: compiling kernels, a minute or two)" \
            if waited > COLD_HINT_AFTER else ""
        show(f"starting: {waited:3.0f} s, world building the model{hint}")
        time.sleep(0.05)
    raise StartupFailed(None, "interrupted during start-up")


def world_notes(world: Component) -> list[str]:
    """The world's line saying it could not raise its scheduling priority, if it printed one.

    It comes with the listening line; the user should see it, not only the world's log.
    """
    try:
        text = world.out_path.read_bytes().decode(errors="replace")
    except OSError:
        return []
    return [line for line in text.splitlines() if REFUSED in line]


def wait_ready(components: Sequence[Component], n_agents: int,
               status: Callable[[], dict[str, Any] | None], stopped: Callable[[], bool],
               show: Callable[[str], None], timeout: float = 1800.0) -> None:
    """Wait until each component printed its ready line and the world counts every agent."""
    t0 = time.monotonic()
    services = [c for c in components if c.ready is not None and c.role != "agent"]
    hosts = [c for c in components if c.ready is not None and c.role == "agent"]
    next_status = 0.0
    joined = 0
    while not stopped():
        dead = first_dead(components)
        if dead is not None:
            raise StartupFailed(dead, f"{dead.name} exited during start-up")
        pending = [f"{c.name} warming up" for c in services if not _printed(c, c.ready)]
        set_up = sum(len(c.ids) for c in hosts if _printed(c, c.ready))
        if set_up < sum(len(c.ids) for c in hosts):
            pending.append("agents setting up")
        now = time.monotonic()
        if now >= next_status:
            next_status = now + 0.1
            st = status()
            if st is not None:
                joined = int(st.get("joined", 0))
        if not pending and joined >= n_agents:
            return
        if now - t0 > timeout:
            raise StartupFailed(None, f"start-up took over {timeout:g} s (waiting for "
                                      f"{', '.join(pending) or 'agents'})")
        parts = list(pending)
        parts.append(f"agents {joined}/{n_agents} joined")
        show(f"starting: {now - t0:3.0f} s, {', '.join(parts)}")
        time.sleep(0.05)
    raise StartupFailed(None, "interrupted during start-up")


def world_ctl(session: Any, sim: str, request: dict[str, Any]) -> dict[str, Any] | None:
    """The world's reply to one ``world/ctl`` request (None: no reply; best effort)."""
    from shoal.protocol import decode, encode, keys

    payload = encode("ctl_request", {"v": 1, **request})
    try:
        for reply in session.get(keys.ctl(sim), payload=payload, timeout=0.5):
            if reply.ok is not None:
                return decode("ctl_reply", reply.ok.payload.to_bytes())
    except Exception:  # noqa: BLE001 - progress and faults are best effort
        return None
    return None


def _printed(component: Component, marker: bytes | None) -> bool:
    try:
        return marker in component.out_path.read_bytes()
    except OSError:
        return False
