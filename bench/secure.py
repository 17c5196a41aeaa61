"""What access control costs: lockstep ticks/s of ``shoal run`` with and without ``--secure``.

Each round runs the same scenario (the launcher tests' small sea, 1 Explorer and N-1
Supporters, one process per agent, lockstep, router and analyzer) three ways, in turn: plain,
``--secure`` (user/password) and ``--secure --mtls``, and reads the world's own cycle rate from
its summary line. Every secured run's credentials are made once, before the rounds (making them
is not what is timed). The baseline is the plain run of the same round, so the ratio, not the
absolute rate, is the figure: on a shared machine whole runs move by 20 % or more.

    .venv/bin/python bench/secure.py                 # N = 10, 400 ticks, 3 rounds
    .venv/bin/python bench/secure.py --n 30 --rounds 5
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "integration"))
from launcher_support import small_scenario  # noqa: E402

SHOAL = [sys.executable, "-m", "shoal.cli"]
RATE = re.compile(r"([0-9.]+) cycles/s")
MODES = {"plain": [], "usrpwd": ["--secure"], "mtls": ["--secure", "--mtls"]}


def run_once(scenario: Path, ticks: int, flags: list[str], creds: Path, tmp: Path) -> float:
    """The world's cycles/s of one run (its summary line)."""
    extra = ["--credentials", str(creds)] if flags else []
    env = dict(os.environ, XDG_RUNTIME_DIR=str(tmp), RUST_LOG="error")
    done = subprocess.run([*SHOAL, "run", str(scenario), "--ticks", str(ticks), "--quiet",
                           "--runs", str(tmp / "runs"), *flags, *extra], capture_output=True,
                          text=True, env=env, timeout=900)
    if done.returncode != 0:
        raise SystemExit(f"shoal run {' '.join(flags)} failed:\n{done.stderr[-2000:]}")
    rates = [float(m.group(1)) for line in done.stdout.splitlines() if "stopped at tick" in line
             for m in [RATE.search(line)] if m]
    if not rates:
        raise SystemExit(f"no cycle rate in the summary:\n{done.stdout[-2000:]}")
    return rates[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10, help="agents (default 10)")
    parser.add_argument("--ticks", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        scenario = small_scenario(tmp / "bench.toml", "benchsecure", duration=3600.0,
                                  supporters=args.n - 1, extra='[channel]\nmodel = "acoustic"\n')
        creds = {mode: tmp / f"creds-{mode}" for mode in MODES}
        for mode, flags in MODES.items():
            if flags:
                subprocess.run([*SHOAL, "secure", str(scenario), "--out", str(creds[mode]),
                                *(["--mtls"] if mode == "mtls" else [])], check=True,
                               capture_output=True)
        rates: dict[str, list[float]] = {mode: [] for mode in MODES}
        for r in range(args.rounds):
            for mode, flags in MODES.items():
                rates[mode].append(run_once(scenario, args.ticks, flags, creds[mode], tmp))
            print(f"round {r + 1}: " + ", ".join(f"{m} {v[-1]:.0f}" for m, v in rates.items()),
                  flush=True)
    print(f"\nN = {args.n} agents, {args.ticks} lockstep ticks, {args.rounds} rounds; load "
          f"average {load:.1f} before the run{' (LOADED: ratios only)' if load > 1.5 else ''}")
    base = statistics.median(rates["plain"])
    for mode, values in rates.items():
        med = statistics.median(values)
        print(f"  {mode:7s} median {med:7.1f} cycles/s (range {min(values):.0f}-"
              f"{max(values):.0f}), {med / base:.2f}x plain")


if __name__ == "__main__":
    main()
