"""What ``bench/chaos.py`` watches while its run goes: the launcher's children and Zenoh's links.

- :class:`Watch` follows ``world/events`` (deadline misses, deaths) and ``world/clock`` on a
  session of this process, and, every 0.1 s until the world's last tick, each child process of
  the launcher in ``/proc``: when it ended (only the killed agents may end early), its CPU time
  and RSS (:class:`Usage`), so the run's own CPU demand can be put beside the machine's cores.
- :func:`link_faults` reads Zenoh's transport log (``RUST_LOG=...zenoh_transport=debug``, which
  the bench sets for its children) for the two ways a link between live processes closes and
  takes the messages in flight with it: its lease expired (nothing, not even a keep-alive,
  arrived for a whole lease: one side or the other was not run), or a blocking put waited past
  Zenoh's limit. A killed agent's links close by end of file instead, which is not a fault.
"""

from __future__ import annotations

import os
import re
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from shoal import protocol

ROLES = ("world", "router", "analyzer")
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")
TRANSPORT_LOG = "error,zenoh_transport=debug"
"""``RUST_LOG`` for the run: Zenoh's errors, and its transport's link events (a few lines per
link opened or closed: nothing per message)."""
_FAULTS = (("lease expired", "expired after"),
           ("a blocked put closed the link", "Unable to push non droppable"))
_STAMP = re.compile(r"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d+)Z")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def children(pid: int, known: dict[int, str] | None = None) -> dict[int, str]:
    """The child processes of ``pid`` (the launcher starts every component itself): pid -> its
    command line, from /proc. One level only, and the command lines of ``known`` pids are not
    read again: this runs at 10 Hz on the cores the run itself needs."""
    known = known or {}
    out: dict[int, str] = {}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids = [int(k) for k in (task / "children").read_text().split()]
        except OSError:
            continue
        for kid in kids:
            if kid in known:
                out[kid] = known[kid]
                continue
            try:
                cmd = Path(f"/proc/{kid}/cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            out[kid] = cmd.decode(errors="replace").strip()
    return out


def running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie (a killed child not yet reaped)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"


def role_of(cmd: str) -> str:
    """``world``, ``router``, ``analyzer`` or ``agents`` from a child's command line."""
    words = cmd.split()
    return next((r for r in ROLES if r in words[:6]), "agents")


@dataclass
class Usage:
    """CPU time and RSS of one child process, sampled from /proc while the world ticks."""

    cmd: str
    cpu0: float | None = None  # s of CPU at the first sample while the world ticked
    cpu: float = 0.0  # s at the last sample
    rss0: float = 0.0  # MiB at the first sample while ticking
    rss: float = 0.0  # MiB at the last sample
    rss_max: float = 0.0

    def sample(self, pid: int, ticking: bool) -> None:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
        except OSError:
            return
        if fields[0] == "Z":
            return
        cpu = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
        rss = int(fields[21]) * PAGE / 2**20
        if ticking and self.cpu0 is None:
            self.cpu0, self.rss0 = cpu, rss
        self.cpu, self.rss, self.rss_max = cpu, rss, max(self.rss_max, rss)


@dataclass
class Watch:
    """What this process saw of the run: world events, and which children ended when."""

    misses: list[tuple[float, float]] = field(default_factory=list)  # (seen at, overrun s)
    deaths: list[tuple[int, int]] = field(default_factory=list)  # (tick, id)
    ended: dict[int, tuple[str, int]] = field(default_factory=dict)  # pid -> (cmd, tick)
    usage: dict[int, Usage] = field(default_factory=dict)  # pid -> its CPU and RSS
    ticks_at: list[tuple[float, float, int]] = field(default_factory=list)  # perf, epoch, tick
    own_cpu: list[float] = field(default_factory=list)  # this process's CPU s while ticking
    tick: int = -1
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_events(self, sample) -> None:
        seen = time.perf_counter()
        msg = protocol.decode("events", sample.payload.to_bytes())
        with self.lock:
            for event in msg["events"]:
                if event.get("type") == "deadline_miss":
                    self.misses.append((seen, float(event["overrun"])))
                elif event.get("type") == "death":
                    self.deaths.append((int(msg["tick"]), int(event["id"])))

    def follow(self, launcher, clock, world_pid, last_tick: int) -> None:
        """Until the world's last tick (or its end): sample the children, note who ends.

        ``clock`` is a ``world/clock`` subscriber with a ring of one (the latest clock is read
        at each look, so this process runs no callback per tick); ``world_pid()`` is the
        world's pid once the run-state names it (None before).
        """
        procs: dict[int, str] = {}
        while launcher.poll() is None:
            sample = clock.try_recv()
            if sample is not None:
                self.tick = int(protocol.decode("clock", sample.payload.to_bytes())["tick"])
            for pid, cmd in children(launcher.pid, procs).items():
                procs.setdefault(pid, cmd)
                self.usage.setdefault(pid, Usage(cmd))
            ticking = self.tick >= 0
            if ticking:
                self.ticks_at.append((time.perf_counter(), time.time(), self.tick))
                self.own_cpu[1:] = []
                self.own_cpu.append(time.process_time())
            for pid, use in self.usage.items():
                use.sample(pid, ticking)
            world = world_pid()
            if self.tick >= last_tick - 1 or (world is not None and not running(world)):
                return  # the world stops: from here on every process ends, as it should
            for pid, cmd in procs.items():
                if pid not in self.ended and not running(pid):
                    self.ended[pid] = (cmd, self.tick)
            time.sleep(0.1)


def link_faults(folder: Path) -> list[tuple[float, str, str]]:
    """``(epoch s, what, log file)`` of each link fault in the run's Zenoh logs (see module)."""
    found = []
    for path in sorted([*folder.glob("run/logs/*.out"), *folder.glob("run/logs/*.err"),
                        *folder.glob("launcher.log")]):
        for line in path.read_text(errors="replace").splitlines():
            what = next((name for name, text in _FAULTS if text in line), None)
            if what is None:
                continue
            stamp = _STAMP.search(_ANSI.sub("", line))
            when = (datetime.fromisoformat(stamp.group(1) + "+00:00").timestamp() if stamp
                    else float("nan"))
            found.append((when, what, path.name))
    return found
