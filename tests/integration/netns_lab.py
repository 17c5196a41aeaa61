"""A private network of hosts for tests: Linux network namespaces joined by a bridge.

``with Lab(4) as lab:`` makes a namespace holding a bridge and ``4`` host namespaces, each with
loopback and one veth ``eth0`` on the bridge at 10.231.<k>.<i+1>/24 (``lab.address(i)``) and a
route for multicast, so Zenoh's scouting stays inside. ``lab.start(i, args, log)`` runs a
command in host ``i``. Leaving the block, normally or by an exception, kills every process the
lab started and deletes every namespace (their veths go with them); namespaces a crashed
earlier run left behind (same prefix, a pid that is gone) are deleted on entry.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

PREFIX = "shoaltest"


def permitted() -> str | None:
    """None when namespaces can be made here, else why not (for a skip)."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"{PREFIX}-probe-{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"`ip netns add` is not permitted: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str, ns: str | None = None) -> None:
    cmd = ["ip", *(["-n", ns] if ns else []), *args]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {done.stderr.strip()}")


def _stale() -> list[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    names = [line.split()[0] for line in out.splitlines() if line.startswith(PREFIX)]
    stale = []
    for name in names:
        pid = name.split("-")[1] if name.count("-") >= 2 else ""
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            stale.append(name)
    return stale


class Lab:
    """``hosts`` namespaces on one bridge; see the module docstring."""

    def __init__(self, hosts: int) -> None:
        self.tag = f"{PREFIX}-{os.getpid()}-{id(self) % 10000}"
        self.subnet = 1 + id(self) % 250
        self.hosts = [f"{self.tag}-h{i}" for i in range(hosts)]
        self.bridge = f"{self.tag}-br"
        self.procs: list[subprocess.Popen] = []

    def address(self, i: int) -> str:
        return f"10.231.{self.subnet}.{i + 1}"

    def __enter__(self) -> Lab:
        for name in _stale():
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
        try:
            self._build()
        except BaseException:
            self.close()
            raise
        return self

    def _build(self) -> None:
        _ip("netns", "add", self.bridge)
        _ip("link", "add", "br0", "type", "bridge", ns=self.bridge)
        _ip("link", "set", "br0", "up", ns=self.bridge)
        for i, host in enumerate(self.hosts):
            _ip("netns", "add", host)
            _ip("link", "add", f"v{i}", "netns", self.bridge, "type", "veth", "peer", "name",
                "eth0", "netns", host)
            _ip("link", "set", f"v{i}", "master", "br0", "up", ns=self.bridge)
            _ip("addr", "add", f"{self.address(i)}/24", "dev", "eth0", ns=host)
            _ip("link", "set", "eth0", "up", "multicast", "on", ns=host)
            _ip("link", "set", "lo", "up", "multicast", "on", ns=host)
            _ip("route", "add", "224.0.0.0/4", "dev", "eth0", ns=host)

    def start(self, i: int, args: list[str], log: Path,
              env: dict[str, str] | None = None) -> subprocess.Popen:
        """Run ``args`` in host ``i`` (output to ``log``); killed when the lab closes."""
        out = open(log, "wb")  # noqa: SIM115 - the process owns it
        proc = subprocess.Popen(["ip", "netns", "exec", self.hosts[i], *args], stdout=out,
                                stderr=subprocess.STDOUT, env={**os.environ, **(env or {})})
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
        for proc in self.procs:
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                pass
        for name in [*self.hosts, self.bridge]:
            subprocess.run(["ip", "netns", "del", name], capture_output=True)

    def __exit__(self, *exc: object) -> None:
        self.close()

    def namespaces_left(self) -> list[str]:
        out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        return [line.split()[0] for line in out.splitlines() if line.startswith(self.tag)]
