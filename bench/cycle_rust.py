"""Rust-hosted rows of ``bench/cycle.py``: the same world and scenario, agents in ``shoal-host``.

One ``shoal-host`` process per agent group (the Explorer, then the N-1 Supporters) runs the
Rust SDK's behaviours; the figures come from the world process itself, the same measure for
the Python-hosted row beside it: its mean lockstep cycle rate and its per-section wall time per
cycle (world sensors and physics, sense puts, waiting for the acts, ...), so a row says where
the cycle goes, and the hosts' own CPU time per cycle (``os.wait4`` less what the joins took),
so it says how much of the wait for acts was the host working. Needs the release build
(``make rust``).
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


def run_rust_cycle(path: Path, groups: list[tuple[str, int, int]], ticks: int) -> dict:
    """One lockstep run of ``path`` with every group in its own ``shoal-host`` process.

    ``groups`` holds ``(kind, first id, count)``. Returns the world's rate and split.
    """
    host = rust.binary(rust.HOST)
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    n = sum(count for _, _, count in groups)
    sim = f"bench-rust-{n}"
    world = subprocess.Popen(
        [PY, "-m", "shoal.cli", "world", str(path), "--sim", sim, "--listen", endpoint,
         "--ticks", str(ticks), "--join-timeout", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    hosts = [subprocess.Popen(
        [str(host), kind, "--id", str(first), "--count", str(count), "--eval-interval", "0",
         "--join-timeout", "120", "--connect", endpoint, "--sim", sim],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        for kind, first, count in groups]
    joined = [_JoinWatch(proc) for proc in hosts]
    cpu = 0.0
    try:
        out, err = world.communicate(timeout=600)
    finally:
        for proc, watch in zip(hosts, joined, strict=True):
            cpu += _reap(proc, 20.0) - watch.cpu_at_join
    rate, split = world_figures(out)
    if not rate:
        raise SystemExit(f"bench/cycle.py: Rust N={n}: no complete run\n{out}\n{err}")
    return {"n": n, "world_cycles": rate, "split": split, "host_cpu_ms": 1e3 * cpu / ticks}


class _JoinWatch:
    """Reads a host's stdout; notes its CPU seconds when it prints that its agents joined.

    The joins (one query per agent) are start-up, not the cycle: subtracted from the host's
    total, what is left is the CPU its agents' cycles cost.
    """

    def __init__(self, proc: subprocess.Popen) -> None:
        self.cpu_at_join = 0.0
        self._proc = proc
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            if ") joined " in line and not self.cpu_at_join:
                self.cpu_at_join = _cpu_seconds(self._proc.pid)


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a running process so far (Linux /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _reap(proc: subprocess.Popen, timeout: float) -> float:
    """Wait for ``proc`` (kill it after ``timeout`` s); its user + system CPU seconds.

    ``os.wait4`` gives the child's own resource usage, so a row can say how much of the
    world's wait for acts was the host's work (joins included) and how much was not.
    """
    deadline = time.monotonic() + timeout
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return usage.ru_utime + usage.ru_stime
        if time.monotonic() >= deadline:
            proc.kill()
        time.sleep(0.02)
