"""A lockstep run's ``world/state`` stream, pinned bit for bit across refactorings.

The in-process engine drives the world's step, sensors, behaviours and (for ``relay``) the
router in the world process's cycle order with no bus; its states equal a bus run's
(tests/test_study_engines.py). A change to any model, kernel or channel that moves a single bit
of any state changes the digest: such a change must be deliberate, and its commit says why and
updates the digest here.
"""

from __future__ import annotations

import copy
import hashlib

import msgpack
import pytest

from shoal import protocol
from shoal.analyzer.study.inprocess import InProcessRun
from shoal.scenarios import load, parse_document, resolve

PINNED = {
    # scenario, simulated seconds: sha256 over every encoded world/state (+ router stats)
    ("explorer_supporters", 2.0):
        "ff977900ce3240bd2b4097d2164f1404496c0f25596e21750407c7652a557188",
    ("relay", 8.0): "a444d99afe49e25ee4772875363e171194789c03b74b6eada150b109a39b9ebf",
}


class Recording(InProcessRun):
    """The in-process run, hashing each ``world/state`` as the world would put it."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.sha = hashlib.sha256()

    def _to_analyzer(self, state) -> None:
        self.sha.update(protocol.encode("state", state))
        super()._to_analyzer(state)


def digest(name: str, duration: float, folder) -> str:
    base = load(name)
    doc = copy.deepcopy(dict(base.raw))
    doc["simulation"] = {**doc["simulation"], "duration": duration}
    run = Recording(parse_document(doc, name, path=resolve(name)[0]), folder)
    run.run()
    if run.router is not None:
        run.sha.update(msgpack.packb(run.router.stats()))
    return run.sha.hexdigest()


@pytest.mark.parametrize(("name", "duration"), list(PINNED))
def test_lockstep_state_stream_is_unchanged(name, duration, tmp_path):
    assert digest(name, duration, tmp_path) == PINNED[name, duration]
