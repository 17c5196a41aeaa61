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
from shoal.analyzer.study.inprocess import InProcessRun
from shoal.scenarios import load, parse_document, resolve

PINNED = {
    # scenario, simulated seconds: sha256 over every encoded world/state (+ router stats)
    ("explorer_supporters", 2.0):
        "379d6595f89812c800cc0a08c5654834f7e06c63ef9420e3b4f2a0bdbdf719d1",
    ("relay", 8.0): "a444d99afe49e25ee4772875363e171194789c03b74b6eada150b109a39b9ebf",
}


def digest(name: str, duration: float, folder) -> str:
    base = load(name)
    doc = copy.deepcopy(dict(base.raw))
    doc["simulation"] = {**doc["simulation"], "duration": duration}
    run = InProcessRun(parse_document(doc, name, path=resolve(name)[0]), folder)
    run.keep_states = True
    run.run()
    h = hashlib.sha256()
    for payload in run.state_payloads:
        h.update(payload)
    if run.router is not None:
        h.update(msgpack.packb(run.router.stats()))
    return h.hexdigest()


@pytest.mark.parametrize(("name", "duration"), list(PINNED))
def test_lockstep_state_stream_is_unchanged(name, duration, tmp_path):
    assert digest(name, duration, tmp_path) == PINNED[name, duration]
