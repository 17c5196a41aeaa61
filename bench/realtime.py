"""Realtime deadline misses: the default scenario at a 10 ms wall-clock cycle.

Starts ``shoal world`` in realtime mode on a free loopback port, hosts the scenario's agents
(the real SDK and behaviours) in this process, and reads the world's own count of deadline
misses (a cycle whose work ended after the next cycle should have started) from its stop line.
Beside it, the baseline of this machine in the same run: the same pacer
(:class:`shoal.world.runtime_clock.RealtimePacer`) driving an empty cycle in a separate process
for the same number of cycles, so a loaded machine's sleep jitter is visible as such.

    .venv/bin/python bench/realtime.py               # 2000 cycles (20 s)
    .venv/bin/python bench/realtime.py --ticks 6000  # the scenario's whole minute

Target: fewer than 1 % of cycles missed.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import threading
import time

from shoal.agents.cli import behaviour_for
from shoal.agents.runner import AgentHost, AgentSpec
from shoal.scenarios import default_path, load

from shoal import net

PY = sys.executable

BASELINE = r"""
import sys
from shoal.world.runtime_clock import RealtimePacer
pacer = RealtimePacer(%f)
for _ in range(%d):
    pacer.wait_next()
print(pacer.deadline_misses, pacer.cycles, pacer.worst_overrun)
"""

STOP = re.compile(r"after (\d+) cycles, ([\d.]+) cycles/s \((\d+) deadline misses")


def baseline(cycle: float, cycles: int) -> tuple[int, int, float]:
    out = subprocess.run([PY, "-c", BASELINE % (cycle, cycles)], capture_output=True, text=True,
                         check=True).stdout.split()
    return int(out[0]), int(out[1]), float(out[2])


def run_world(ticks: int, cycle: float) -> tuple[int, int, float, str]:
    path = default_path()
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    sim = "bench-realtime"
    world = subprocess.Popen(
        [PY, "-m", "shoal.cli", "world", str(path), "--sim", sim, "--listen", endpoint,
         "--mode", "realtime", "--cycle", str(cycle), "--ticks", str(ticks)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    session = net.open_session({"connect": [endpoint], "sim": sim})
    status: dict = {}
    scenario = load(path)
    specs = [AgentSpec(kind=g.kind, behaviour=behaviour_for(g.kind, g.behaviour), id=i)
             for g in scenario.agents for i in g.ids]
    host = AgentHost(session, sim, specs, join_timeout=60, eval_interval=0)
    try:
        host.join()
        watcher = threading.Thread(target=_last_status, args=(session, sim, status), daemon=True)
        watcher.start()
        host.run()
    finally:
        host.close()
        session.close()
        out, err = world.communicate(timeout=60)
    match = STOP.search(out)
    if match is None:
        raise SystemExit(f"bench/realtime.py: the world did not report its stop\n{out}\n{err}")
    ms = next((line.split("ms per cycle:")[1].strip() for line in out.splitlines()
               if "ms per cycle" in line), "")
    return int(match.group(1)), int(match.group(3)), float(match.group(2)), ms, status


def _last_status(session, sim: str, status: dict) -> None:
    """Keep the world's latest ``world/ctl`` status in ``status`` (every 0.5 s) while it runs."""
    from shoal.protocol import decode, encode, keys

    request = encode("ctl_request", {"v": 1, "cmd": "status"})
    while True:
        try:
            replies = list(session.get(keys.ctl(sim), payload=request, timeout=1.0))
        except Exception:  # noqa: BLE001 - the session is closing
            return
        for reply in replies:
            if reply.ok is not None:
                status.update(decode("ctl_reply", reply.ok.payload.to_bytes())["status"])
        time.sleep(0.5)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--cycle", type=float, default=0.01)
    args = parser.parse_args()
    cycles, misses, rate, ms, status = run_world(args.ticks, args.cycle)
    base_misses, base_cycles, worst = baseline(args.cycle, args.ticks)
    frac = misses / max(cycles, 1)
    base_frac = base_misses / max(base_cycles, 1)
    print(f"realtime, default scenario, cycle {1e3 * args.cycle:g} ms, {cycles} cycles "
          f"({rate:.1f} cycles/s)")
    print(f"  world deadline misses: {misses} ({100 * frac:.2f} %)  target < 1 %: "
          f"{'ok' if frac < 0.01 else 'MISSED'}")
    late = status.get("late_start_misses")
    if late is not None:
        print(f"  of which late starts (the cycle's own work fitted, the process was run late): "
              f"{late} (status before the last 0.5 s); the longest work of one cycle: "
              f"{status.get('worst_cycle_work_ms', float('nan')):.2f} ms of {1e3 * args.cycle:g}")
    print(f"  baseline (empty cycle, same pacer): {base_misses} of {base_cycles} "
          f"({100 * base_frac:.2f} %, worst overrun {1e3 * worst:.2f} ms)")
    print(f"  world ms per cycle: {ms}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
