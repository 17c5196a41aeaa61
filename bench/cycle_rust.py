"""Rust-hosted rows of ``bench/cycle.py``: the same world and scenario, agents in ``shoal-host``.

One ``shoal-host`` process per agent group (the Explorer, then the N-1 Supporters) runs the
Rust SDK's behaviours; the figures come from the world process itself, the same measure for
the Python-hosted row beside it: its mean lockstep cycle rate and its per-section wall time per
cycle (world sensors and physics, sense puts, waiting for the acts, ...), so a row says where
the cycle goes. Beside them, CPU time per cycle from ``/proc`` between the last join and the
world's last cycle: the hosts' (how much of the wait for acts was the hosts working), the
world's main thread (every section of the cycle runs on it, so its CPU per cycle bounds the rate
however fast the hosts are) and the world's other threads (Zenoh's I/O, which shares the two
cores with both). Needs the release build (``make rust``).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

from shoal import rust
from shoal.bus import net

PY = sys.executable
_RATE = re.compile(r"after (\d+) cycles, ([\d.]+) cycles/s")
_DIGEST = re.compile(r"world/state sha256 ([0-9a-f]{64})")


def world_figures(out: str) -> tuple[float, dict[str, float]]:
    """The world's mean cycle rate and its ms per cycle by section, from its stop lines."""
    rate = next((float(m.group(2)) for m in map(_RATE.search, out.splitlines()) if m), 0.0)
    split: dict[str, float] = {}
    for line in out.splitlines():
        if "ms per cycle:" in line:
            body = line.split("ms per cycle:", 1)[1]
            sections, _, handled = body.partition("(acts handled:")
            for part in sections.split(","):
                name, _, value = part.strip().rpartition(" ")
                if name:
                    split[name] = float(value)
            if handled.strip(" )"):
                split["acts handled"] = float(handled.strip(" )"))
    return rate, split


def split_text(split: dict[str, float]) -> str:
    """``name ms (share %)`` for the sections of one cycle, largest first."""
    total = sum(v for k, v in split.items() if k != "acts handled") or 1.0
    parts = sorted(((v, k) for k, v in split.items() if k != "acts handled"), reverse=True)
    return ", ".join(f"{k} {v:.2f} ms ({100 * v / total:.0f}%)" for v, k in parts[:6])


def run_rust_cycle(path: Path, groups: list[tuple[str, int, int]], ticks: int, *,
                   join_timeout: float = 120.0, net_args: tuple[str, ...] = (),
                   host_args: tuple[str, ...] = (), world_args: tuple[str, ...] = ()) -> dict:
    """One lockstep run of ``path`` with every group in its own ``shoal-host`` process.

    ``groups`` holds ``(kind, first id, count)``; ``join_timeout`` is the world's and the
    hosts' (10,000 agents join for minutes on a loaded machine: ``bench/scale.py``). Returns
    the world's rate and split, and the CPU per cycle of the hosts and of the world (its main
    thread apart: the cycle's serial path), each from the last join to the world's last
    cycle, so neither the joins nor the
    hosts' shutdown count. ``net_args`` go to the world and every host (``--config FILE``: a
    grown swarm's longer lease, as ``shoal run`` gives it). A run that does not complete names
    the last lines each host wrote to stderr. ``host_args`` go to the hosts only (``--senses
    per-agent``: each agent's senses on its own key instead of the host's bundle), and
    ``world_args`` to the world only (``--state-digest``: the result's ``state_digest`` is then
    the world's SHA-256 of every ``world/state`` it put).
    """
    host = rust.binary(rust.HOST)
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    n = sum(count for _, _, count in groups)
    sim = f"bench-rust-{n}"
    world = subprocess.Popen(
        [PY, "-m", "shoal.cli", "world", str(path), "--sim", sim, "--listen", endpoint,
         "--ticks", str(ticks), "--join-timeout", f"{join_timeout:g}", *net_args, *world_args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = _Collect(world.stdout), _Collect(world.stderr)
    out.wait_for("listening on", join_timeout, world)
    hosts = [subprocess.Popen(
        [str(host), kind, "--id", str(first), "--count", str(count), "--eval-interval", "0",
         "--join-timeout", f"{join_timeout:g}", "--connect", endpoint, "--sim", sim, *net_args,
         *host_args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for kind, first, count in groups]
    said = [_Collect(proc.stderr) for proc in hosts]
    joined = [_JoinWatch(proc) for proc in hosts]
    try:
        start, end = _cpu_while_running(world, hosts, joined, timeout=600.0 + join_timeout)
    finally:
        for proc in hosts:
            reap(proc, 20.0)
    world.wait()
    rate, split = world_figures(out.text())
    if not rate or start is None or end is None:
        hosts_said = "".join(f"host {g[1]}+{g[2]}: {line}"
                             for g, c in zip(groups, said, strict=True)
                             for line in c.text().splitlines(True)[-3:])
        raise SystemExit(f"bench/cycle.py: Rust N={n}: no complete run\n{out.text()}\n{err.text()}"
                         f"\n{hosts_said}")
    per_cycle = {k: 1e3 * (end[k] - start[k]) / ticks for k in end}
    digest = _DIGEST.search(out.text())
    return {"n": n, "world_cycles": rate, "split": split, "world_out": out.text(),
            "state_digest": digest.group(1) if digest else None,
            "host_cpu_ms": per_cycle["hosts"],
            "world_main_ms": per_cycle["world main"], "world_other_ms": per_cycle["world other"]}


def _cpu_while_running(world: subprocess.Popen, hosts: list[subprocess.Popen],
                       joined: list[_JoinWatch], timeout: float):
    """CPU seconds (hosts, world main thread, world's other threads) at the last join and at
    the world's last poll before it exits (None where it never got there).

    A thread is counted at the last value it was seen with, so a Zenoh thread that ends as the
    world closes keeps what it spent.
    """
    deadline = time.monotonic() + timeout
    start = None
    seen: dict[int, float] = {}
    hosts_cpu = 0.0
    while world.poll() is None and time.monotonic() < deadline:
        try:
            threads = _thread_cpu(world.pid)
            hosts_now = sum(_cpu_seconds(proc.pid) for proc in hosts)
        except OSError:
            break  # the world is exiting
        if start is None and all(watch.cpu_at_join for watch in joined):
            start = _split(world.pid, threads, hosts_now)
            seen = dict(threads)
        elif start is not None:
            seen.update(threads)
            hosts_cpu = hosts_now
        time.sleep(0.02)
    if world.poll() is None:
        world.kill()
    end = _split(world.pid, seen, hosts_cpu) if start is not None and hosts_cpu else None
    return start, end


def _split(world_pid: int, threads: dict[int, float], hosts: float) -> dict[str, float]:
    others = sum(cpu for tid, cpu in threads.items() if tid != world_pid)
    return {"hosts": hosts, "world main": threads.get(world_pid, 0.0), "world other": others}


def _thread_cpu(pid: int) -> dict[int, float]:
    """User + system CPU seconds of each thread of a running process (Linux /proc)."""
    result = {}
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            fields = Path(f"/proc/{pid}/task/{task}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # a thread that just ended
        result[int(task)] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return result


class _Collect:
    """Reads a pipe to its end on a thread (the world's output, kept for its stop lines)."""

    def __init__(self, pipe) -> None:
        self._lines: list[str] = []
        self._thread = threading.Thread(target=lambda: self._lines.extend(pipe), daemon=True)
        self._thread.start()

    def text(self) -> str:
        self._thread.join(10.0)
        return "".join(self._lines)

    def wait_for(self, needle: str, timeout: float, proc: subprocess.Popen) -> None:
        """Until a line holding ``needle`` was read (or ``proc`` ended, or ``timeout`` s).

        The hosts start once the world listens, as ``shoal run`` starts them: started beside
        a world still building 10,000 agents, each of their agents retried its join query
        every 0.2 s, and the hosts grew to ~1 GB each and slowed the world's start.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if any(needle in line for line in list(self._lines)):
                return
            time.sleep(0.05)


class _JoinWatch:
    """Reads a host's stdout; notes its CPU seconds when it prints that its agents joined."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.cpu_at_join = 0.0
        self._proc = proc
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            if ") joined " in line and not self.cpu_at_join:
                self.cpu_at_join = _cpu_seconds(self._proc.pid) or 1e-9


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a running process so far (Linux /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def reap(proc: subprocess.Popen, timeout: float) -> None:
    """Wait up to ``timeout`` s for a bench process to end, then kill it: none is left behind."""
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
