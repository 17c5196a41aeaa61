"""The realtime world's scheduling priority (shoal.world.runtime.priority), in child processes:
the policy a thread ends with, and what is said when the kernel refuses."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

from shoal.world.runtime.priority import PriorityError, raise_priority

PROBE = """
import os, sys
from shoal.world.runtime.priority import PriorityError, raise_priority
try:
    said = raise_priority(sys.argv[1], sys.argv[2])
except PriorityError as exc:
    print("error:", exc)
    raise SystemExit(2)
policy = {os.SCHED_RR: "rr", os.SCHED_OTHER: "other"}.get(os.sched_getscheduler(0), "?")
print(policy, os.getpriority(os.PRIO_PROCESS, 0), said)
"""


def probe(choice: str, mode: str, *prefix: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*prefix, sys.executable, "-c", PROBE, choice, mode],
                          capture_output=True, text=True, timeout=60)


def without_sys_nice() -> list[str]:
    """A command prefix that runs its command without CAP_SYS_NICE (as a user would)."""
    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and setpriv to drop CAP_SYS_NICE from a child")
    return ["setpriv", "--inh-caps=-sys_nice", "--bounding-set=-sys_nice"]


def test_lockstep_and_none_leave_the_world_as_it_was() -> None:
    assert raise_priority("auto", "lockstep") == ""
    assert raise_priority("none", "realtime") == ""
    with pytest.raises(PriorityError, match="--priority: expected one of"):
        raise_priority("fast", "realtime")


def test_auto_in_realtime_takes_round_robin_where_permitted() -> None:
    if os.geteuid() != 0:
        pytest.skip("SCHED_RR needs root or CAP_SYS_NICE here")
    out = probe("auto", "realtime")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[0] == "rr" and "SCHED_RR 1" in out.stdout
    nice = probe("nice", "realtime")
    assert nice.stdout.split()[:2] == ["other", "-10"], nice.stdout + nice.stderr


def test_refused_auto_says_why_and_runs_on_and_refused_explicit_stops() -> None:
    prefix = without_sys_nice()
    auto = probe("auto", "realtime", *prefix)
    assert auto.returncode == 0, auto.stderr
    unchanged = f"other {os.getpriority(os.PRIO_PROCESS, 0)} "  # the nice value it inherited
    assert auto.stdout.startswith(unchanged + "could not raise its scheduling priority (rr: ")
    assert "CAP_SYS_NICE" in auto.stdout and "--world-priority none" in auto.stdout
    explicit = probe("rr", "realtime", *prefix)
    assert explicit.returncode == 2
    assert explicit.stdout.startswith("error: --priority rr: not permitted (rr: ")
