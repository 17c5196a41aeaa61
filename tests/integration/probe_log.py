"""Where the test behaviours (known_thrust, inbox_probe) leave what they saw, at process exit.

``SHOAL_TEST_SENSE_LOG`` names a folder; each hosted agent writes ``<folder>/<prefix>-<id>.json``
with the JSON of ``record(agent)``. Without the variable nothing is written.
"""

from __future__ import annotations

import atexit
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any


def log_at_exit(prefix: str, hosted: list[Any], record: Callable[[Any], object]) -> None:
    """At exit, write ``record(agent)`` of every agent in ``hosted`` (filled in later)."""

    def dump() -> None:
        folder = os.environ.get("SHOAL_TEST_SENSE_LOG")
        if not folder:
            return
        for agent in hosted:
            Path(folder, f"{prefix}-{agent.info.id}.json").write_text(json.dumps(record(agent)))

    atexit.register(dump)
