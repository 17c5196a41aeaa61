"""A test's eyes inside a network namespace: ``world/events`` and ``world/clock`` as JSON lines.

``python event_tap.py SIM OUT --connect ENDPOINT`` (started in a lab host by
tests/integration/netns_lab.py) appends one line per event (``{"tick", "type", "id", "source",
...}``) and one per tenth clock (``{"type": "clock", "tick"}``) to ``OUT``, flushed at once,
until it is killed: the test process cannot open a session inside the namespaces, so it reads
this file (:func:`wait_line`) to follow the run.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections.abc import Callable
from pathlib import Path

import msgpack


def wait_line(path: Path, predicate: Callable[[list[dict]], bool], timeout: float,
              what: str) -> list[dict]:
    """The tap's records once ``predicate(records)`` holds; AssertionError after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        records = read(path)
        if predicate(records):
            return records
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not seen within {timeout:g} s "
                                 f"(last records: {records[-5:]})")
        time.sleep(0.1)


def read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    return [json.loads(line) for line in lines if line.endswith("}")]


def last_clock(records: list[dict]) -> int:
    return max((r["tick"] for r in records if r["type"] == "clock"), default=-1)


def main() -> None:
    from shoal.bus import net

    parser = argparse.ArgumentParser()
    parser.add_argument("sim")
    parser.add_argument("out")
    parser.add_argument("--connect", required=True)
    parser.add_argument("--listen", action="append", default=[])
    args = parser.parse_args()
    options = net.NetworkOptions(connect=(args.connect,), listen=tuple(args.listen),
                                 sim=args.sim)
    session = net.open_session(net.session_config(options))
    out = open(args.out, "a")  # noqa: SIM115 - written until the process is killed
    lock = threading.Lock()

    def write(record: dict) -> None:
        with lock:
            out.write(json.dumps(record) + "\n")
            out.flush()

    def on_events(sample) -> None:
        msg = msgpack.unpackb(sample.payload.to_bytes())
        for event in msg["events"]:
            write({"tick": msg["tick"], "wall": time.time(),
                   **{k: v for k, v in event.items() if isinstance(v, str | int | float)}})

    def on_clock(sample) -> None:
        tick = msgpack.unpackb(sample.payload.to_bytes())["tick"]
        if tick % 10 == 0:
            write({"type": "clock", "tick": tick, "wall": time.time()})

    prefix = f"shoal/{args.sim}"
    subscribers = [session.declare_subscriber(f"{prefix}/world/events", on_events),
                   session.declare_subscriber(f"{prefix}/world/clock", on_clock)]
    try:
        threading.Event().wait()
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()
        session.close()


if __name__ == "__main__":
    main()
