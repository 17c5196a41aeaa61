"""The Rust agent binaries for tests: found where ``shoal run`` finds them, or the test skips.

Without a build (an engineer's local run with no cargo step) a test that needs them is skipped
with the command that builds them; under CI (``CI`` set: ``.ci/run`` builds them first through
``make test``) a missing binary fails the test instead.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from shoal import rust


def rust_binary(name: str = rust.HOST) -> Path:
    """The built binary ``name``, else skip (fail under CI) naming the build command."""
    try:
        return rust.binary(name)
    except rust.RustBinaryMissing as exc:
        if os.environ.get("CI"):
            pytest.fail(f"CI builds the Rust agents before the tests: {exc}")
        pytest.skip(str(exc))
