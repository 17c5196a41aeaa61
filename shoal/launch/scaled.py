"""``shoal run --agents N [--language rust]``: the run's scenario grown to N agents, in its folder.

The grown document (:func:`shoal.scenarios.scale.scale_document`) is written to the run
folder as ``scenario-<N>.toml`` and checked like any scenario file; every component of the run
(world, router, analyzer, agents) then reads that file, so they all see the same scenario, and
the folder keeps what was run (``shoal run <folder>/scenario-<N>.toml`` runs it again).

A swarm of thousands also gets a longer Zenoh lease and a longer wait on a full send queue
(:func:`lease_network`): while its agents declare their keys and tokens, Zenoh's routing in the
world handles each declaration against every other process's, and a link whose keep-alives
wait behind that work past the default 1 s lease is closed, as is one whose blocking queue
stays full for Zenoh's default 5 s while a starved host catches up; either takes the world's
token from a host, which then leaves (docs/runtime.md, Scale).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from shoal.analyzer.study.store import scenario_toml, write_atomic
from shoal.bus import net
from shoal.scenarios.scale import scale_document


def write_scaled(scenario: Any, agents: int, language: str | None, folder: Path) -> Path:
    """The scaled copy of ``scenario`` (a parsed Scenario) written into ``folder``."""
    doc = scale_document(scenario.raw, agents, language=language)
    path = folder / f"scenario-{agents}.toml"
    write_atomic(path, scenario_toml(doc, Path(scenario.base_dir)))
    return path


def scaled_scenario(scenario: Any, opts: Any, folder: Path) -> Any:
    """The run's scenario grown to ``opts.agents`` (moved to ``opts.language``), checked."""
    from shoal.preflight import check_scenario

    agents = opts.agents if opts.agents is not None else scenario.num_agents
    path = write_scaled(scenario, agents, opts.language, folder)
    return check_scenario(str(path), seed=opts.seed, mode=opts.mode).scenario


LEASE_PER_AGENT_MS = 2
"""Milliseconds of Zenoh lease per agent of the run, beyond the default (20 s at 10,000)."""
BLOCK_WAIT_MS = 5000
"""Zenoh's own wait on a full blocking queue before it closes the link (5 s)."""


def lease_network(network: Any, agents: int, folder: Path, secure: bool = False) -> Any:
    """``network`` with a Zenoh config file of a lease and a queue wait grown with ``agents``.

    The file, written to the run folder, sets the lease and the wait before a link whose
    blocking queue stays full is closed, for every process of the run. Below 500 agents, or
    when the user gave ``--config`` (theirs wins) or ``secure`` (each identity's own config
    file), ``network`` as it is. A killed process is still seen gone at once (its socket
    closes); only a hung one takes up to the lease.
    """
    lease = LEASE_PER_AGENT_MS * agents
    if lease <= net.LEASE_MS or network.config or secure:
        return network
    path = folder / "zenoh-lease.json5"
    block = {"wait_before_close": 1000 * max(BLOCK_WAIT_MS, lease)}  # µs
    tx = {"lease": lease, "keep_alive": net.KEEP_ALIVE,
          "queue": {"congestion_control": {"block": block}}}
    write_atomic(path, (json.dumps({"transport": {"link": {"tx": tx}}}, indent=2) + "\n").encode())
    return replace(network, config=str(path))
