"""Hosting layout of ``shoal run``: one process per agent against one host per group.

Runs the default scenario through the real launcher (``shoal run --ticks N --quiet``, no
router, no analyzer: the world and the agents only) with ``--per-process 1`` and
``--per-process K`` (K = 11, every group in one process), alternating, ``--repeat`` times each,
and reads the world's own mean cycle rate from its stop line in the run folder
(``logs/world.out``). Prints each run, the median per layout and the ratio of the medians
(K over 1), so the figure is a ratio measured in the same session on the same machine.

    .venv/bin/python bench/launch_layout.py                  # 2000 ticks, 3 runs each
    .venv/bin/python bench/launch_layout.py --ticks 5000 --repeat 5
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

SHOAL = [sys.executable, "-m", "shoal.cli"]
RATE = re.compile(r"after (\d+) cycles, ([\d.]+) cycles/s")


def one_run(per_process: int, ticks: int, root: Path, k: int) -> float:
    """The world's mean cycle rate of one ``shoal run`` with ``--per-process per_process``."""
    folder = root / f"pp{per_process}-{k}"
    out = subprocess.run([*SHOAL, "run", "--ticks", str(ticks), "--quiet", "--no-router",
                          "--no-analyzer", "--per-process", str(per_process), "--run-dir",
                          str(folder)], capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise SystemExit(f"shoal run failed ({out.returncode}):\n{out.stderr[-2000:]}")
    match = RATE.search((folder / "logs" / "world.out").read_text())
    if match is None:
        raise SystemExit(f"no rate in {folder / 'logs' / 'world.out'}")
    return float(match.group(2))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--hosted", type=int, default=11, help="K of the second layout")
    args = p.parse_args()
    rates: dict[int, list[float]] = {1: [], args.hosted: []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            for per in rates:
                rate = one_run(per, args.ticks, Path(tmp), k)
                rates[per].append(rate)
                print(f"run {k + 1}: --per-process {per:>2}: {rate:8.1f} cycles/s", flush=True)
    med = {per: statistics.median(r) for per, r in rates.items()}
    for per, r in rates.items():
        print(f"--per-process {per:>2}: median {med[per]:8.1f} cycles/s "
              f"(range {min(r):.1f} .. {max(r):.1f}, {len(r)} runs of {args.ticks} ticks)")
    print(f"ratio --per-process {args.hosted} / --per-process 1: "
          f"{med[args.hosted] / med[1]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
