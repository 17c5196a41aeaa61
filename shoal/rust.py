"""Find the Rust agent binaries (``agents/rust``) and build their command lines for the launcher.

``shoal run`` never compiles: a scenario group with ``language = "rust"`` runs the prebuilt
``shoal-host`` binary, found in ``agents/rust/target/release/`` of this checkout (what
``make rust`` or the command in :data:`BUILD_COMMAND` produces) or else on ``PATH`` (e.g. after
``cargo install --path agents/rust/shoal-agent``). When neither has it, the run stops before any
process starts (exit status 2) with an error naming the build command.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path

from shoal.errors import ShoalError

ROOT = Path(__file__).resolve().parents[1]
WORKSPACE = ROOT / "agents" / "rust"
RELEASE = WORKSPACE / "target" / "release"
BUILD_COMMAND = "cargo build --release --manifest-path agents/rust/Cargo.toml"
HOST = "shoal-host"
SINGLE = ("shoal-explorer", "shoal-supporter", "shoal-beacon", "shoal-tender")
BEHAVIOURS = {  # the packaged Rust behaviours and the kinds they are the default for
    "explorer": "explorer", "supporter": "supporter", "beacon": "beacon", "node": "beacon",
    "tender": "tender", "auv": "tender",
}
LANGUAGES = ("python", "rust")


class RustBinaryMissing(ShoalError):
    """A Rust agent binary is not built; the message names the command that builds it."""


def binary(name: str = HOST) -> Path:
    """The path of the Rust binary ``name``: the workspace's release build, else ``PATH``."""
    built = RELEASE / name
    if built.is_file() and os.access(built, os.X_OK):
        return built
    found = shutil.which(name)
    if found:
        return Path(found)
    raise RustBinaryMissing(
        f"the Rust agent binary {name} is not built (looked in {RELEASE} and on PATH); build it "
        f"once with `{BUILD_COMMAND}` (or `make rust`) from {ROOT}; without cargo, install Rust "
        "from https://rustup.rs or run the group's agents in Python (language = \"python\")")


def require(scenario: object) -> None:
    """Raise :class:`RustBinaryMissing` when the scenario has Rust groups and no built host."""
    if any(getattr(g, "language", "python") == "rust" for g in getattr(scenario, "agents", ())):
        binary(HOST)


def default_behaviour(kind: str) -> str | None:
    """The packaged Rust behaviour of ``kind`` (None: there is none)."""
    return BEHAVIOURS.get(kind)


def host_argv(kind: str, behaviour: str, ids: Sequence[int], *, join_timeout: float,
              eval_interval: float, network_argv: Sequence[str],
              realtime: bool = False, own_keys: bool = False) -> list[str]:
    """The ``shoal-host`` command line hosting agents ``ids`` (contiguous) of one group.

    ``realtime``: the host runs Zenoh's I/O on one thread (``--io-threads one``). In realtime
    the world does not wait for the hosts, so what matters is the CPU each tick costs them (it
    is taken from the world on a busy machine), not the latency a lockstep cycle waits for.
    ``own_keys``: subscribe to each agent's own keys however many the host holds, and take
    the senses one by one (under ``--secure``, whose access rules refuse a host's wildcards
    and its sense bundle's key: docs/security.md; the world declines the bundle there anyway).
    """
    return [str(binary(HOST)), kind, "--behaviour", behaviour, "--id", str(ids[0]),
            "--count", str(len(ids)), "--join-timeout", f"{join_timeout:g}",
            "--eval-interval", f"{eval_interval:g}",
            *(["--io-threads", "one"] if realtime else []), *network_argv,
            *(["--subscriptions", "per-agent", "--senses", "per-agent"] if own_keys else [])]
