"""What the join reply tells an agent (SPEC §4.2) and which slot an id-less join takes (§5.1)."""

from __future__ import annotations

import math

from shoal.protocol import decode, encode
from shoal.scenarios import load
from shoal.world.build import build_model
from shoal.world.kindinfo import kind_params
from shoal.world.runtime.roster import Roster


def test_kind_params_give_the_meaning_of_the_commands_and_the_sonar_beams():
    model = build_model(load(None))
    kinds = {k.name: k for k in model.bodies.kinds}
    supporter = kind_params(kinds["supporter"], model.sensors)
    assert supporter["mass"] == 15.0 and supporter["radius"] == 0.35
    assert supporter["thrust_max"] == [40.0, 20.0, 20.0]  # a mobile kind's default, N
    assert supporter["speed_max"] == 2.0 and supporter["mobile"] is True
    assert math.isclose(supporter["pitch_max"], math.radians(60.0))
    assert supporter["sonar_beams"] == [[0.0, 0.0], [0.0, -45.0], [0.0, -90.0]]
    assert supporter["sonar_max_range"] == 50.0
    assert supporter["signal_max_range"] == 80.0  # [sensors.signal] max_range of the scenario
    assert "signal_max_range" not in kind_params(kinds["explorer"], model.sensors)
    reply = {"v": 1, "ok": True, "id": 1, "kind": "supporter", "sim": "s", "pos": [0.0] * 3,
             "heading": 0.0, "dt": 0.01, "tick": 0, "mode": "lockstep", "sensors": [],
             "kind_params": supporter}
    assert decode("join_reply", encode("join_reply", reply))["kind_params"] == supporter


def test_an_id_less_join_takes_a_dead_agents_slot_once_every_slot_was_joined():
    roster = Roster(["explorer", "supporter", "supporter"], on_death=lambda agent_id: None)
    assert roster.join("supporter", None).id == 1
    roster.token_put(1)
    assert roster.join("supporter", None).id == 2
    roster.token_put(2)
    refused = roster.join("supporter", None)
    assert refused.id is None and "every 'supporter' slot is taken" in refused.error
    roster.token_gone(2)  # agent 2 died
    assert roster.join("supporter", None).id == 2
    assert roster.join("supporter", None).id is None  # reserved for the new agent now
    assert roster.join("explorer", None).id == 0


def test_spec_maps_every_suite_entry_to_the_sense_keys_the_world_writes():
    import re
    from pathlib import Path

    from shoal.world.sensors import READING_KEYS

    spec = (Path(__file__).resolve().parents[1] / "protocol" / "SPEC.md").read_text()
    table = spec.split("| suite entry | `sense.sensors` keys |")[1].split("\n\n")[0]
    mapped: dict[str, tuple[str, ...]] = {}
    for row in table.strip().splitlines()[1:]:
        entries, keys = (re.findall(r"`(\w+)`", cell) for cell in row.strip("|").split("|"))
        for entry in entries:
            mapped[entry] = tuple(keys) if keys else (entry,)
    assert mapped == READING_KEYS
