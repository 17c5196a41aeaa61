"""Media are plugins: a medium from outside the package, named by one scenario line, is the
channel the router applies; an unknown medium or model is an error naming it.

docs/router.md's "Adding a medium" shows exactly tests/led_medium.py and :data:`SCENARIO`
(checked here), so the documented example is the one that runs.
"""

import re
from pathlib import Path

import msgpack
import numpy as np
import pytest

from shoal import protocol
from shoal.errors import ScenarioError
from shoal.router import links
from shoal.router.config import ChannelConfig
from shoal.router.core import RouterCore
from shoal.router.los import LineOfSight
from shoal.router.media import REGISTRY, Medium, resolve
from shoal.scenarios import load
from shoal.world.terrain import Terrain

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = """\
[channel.optical]
use = "led_medium:MEDIUM"    # this one line puts the LED modem on the optical medium
range_m = 25.0
"""


def section(title: str) -> str:
    text = (ROOT / "docs" / "router.md").read_text()
    return text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_docs_show_exactly_this_example():
    blocks = re.findall(r"```(\w+)\n(.*?)```", section("Adding a medium"), re.S)
    assert ("python", (ROOT / "tests" / "led_medium.py").read_text()) in blocks
    assert any(lang == "toml" and SCENARIO in body for lang, body in blocks)


def scenario_channel(tmp_path) -> ChannelConfig:
    default = (ROOT / "scenarios" / "explorer_supporters.toml").read_text()
    text = default.replace('[channel]\nmodel = "acoustic"\n', SCENARIO)
    assert text != default
    path = tmp_path / "led.toml"
    path.write_text(text)
    scenario = load(path)
    return ChannelConfig.from_config(scenario.channel, where=scenario.where("channel"))


def state(tick: int, pos: np.ndarray) -> dict:
    return {"tick": tick, "time": tick * 0.01, "n": len(pos),
            "pos": protocol.pack_array(pos, "<f8"),
            "alive": protocol.pack_array(np.ones(len(pos)), "u1")}


def test_a_medium_from_outside_the_package_carries_the_frames(tmp_path):
    channel = scenario_channel(tmp_path)
    assert channel.model == "optical" and channel.optical.range_m == 25.0
    flat = LineOfSight.from_terrain(Terrain(np.full((17, 17), -40.0), spacing=(8.0, 8.0)))
    core = RouterCore(channel, seed=1, los=flat)
    pos = np.array([[10.0, 10.0, -20.0], [30.0, 10.0, -20.0], [50.0, 10.0, -20.0]])
    core.on_state(state(0, pos))
    tx = {"v": 1, "id": 0, "frame": 7, "medium": "optical", "dst": -1, "data": b"hi",
          "tick": 0}
    assert core.on_tx("sim/tx/0", 0, msgpack.packb(tx)).errors == []
    out = core.on_state(state(1, pos))
    out.extend(core.on_state(state(2, pos)))
    assert [(r, m["src"], m["frame"], m["snr_db"]) for r, m in out.rx] == [(1, 0, 7, 10.0)]
    assert core.tally.table()[2].sum(axis=0)[links.BELOW_THRESHOLD] == 1  # 40 m: out of range
    big = {**tx, "frame": 8, "data": bytes(1025)}
    error = core.on_tx("sim/tx/0", 0, msgpack.packb(big)).errors
    assert "max_frame_bytes of 1024" in error[0][1]["reason"]


def test_a_bad_key_of_the_plugin_names_its_table(tmp_path):
    with pytest.raises(ScenarioError) as err:
        ChannelConfig.from_config({"optical": {"use": "led_medium:MEDIUM", "colour": "blue"}},
                                  where="x.toml: channel")
    assert err.value.where == "x.toml: channel.optical.colour"


@pytest.mark.parametrize(("table", "where", "words"), [
    ({"model": "acoustic+radio"}, "channel.model", "unknown medium 'radio'"),
    ({"radio": {}}, "channel.radio", "unknown medium 'radio'"),
    ({"model": "optical+optical"}, "channel.model", "named twice"),
    ({"optical": {"use": "led_medium:NOPE"}}, "channel.optical.use", "not a shoal.router"),
    ({"optical": {"use": "no_such_module:MEDIUM"}}, "channel.optical.use", "cannot import"),
    ({"optical": {"use": "led_medium"}}, "channel.optical.use", "module:attr"),
])
def test_an_unknown_medium_is_an_error_naming_it(table, where, words):
    with pytest.raises(ScenarioError) as err:
        ChannelConfig.from_config(table, where="channel")
    assert err.value.where == where and words in str(err.value)


def test_the_registry_names_every_medium_the_wire_carries():
    assert tuple(REGISTRY) == protocol.schema.MEDIA
    for name in REGISTRY:
        assert isinstance(resolve(name, None, where="t"), Medium)
