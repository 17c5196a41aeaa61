"""The sensor registry: everything about the built-in sensors is read from their descriptions.

The protocol's copy of the keys (``protocol/sense_keys.py``) and docs/sensors.md's tables are
generated from the descriptions and current, SPEC §4.2/§4.3's tables agree with them; a
scenario's ``use`` that does not name a sensor is an error naming the scenario file and the key.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.protocol.schema import SENSOR_FIELDS
from shoal.world.sensors import (
    DEFAULT_NOISE,
    REGISTRY,
    SENSOR_NAMES,
    SenseKey,
    Sensor,
    SensorModel,
    builtin,
)
from shoal.world.sensors.keys_gen import main as keys_gen

ROOT = Path(__file__).resolve().parents[1]
WHERE = "scenarios/x.toml: sensors"


def rows(text: str, header: str) -> list[list[str]]:
    """The rows of the markdown table whose header line starts with ``header``."""
    lines = text.split(header, 1)[1].splitlines()[2:]
    out = []
    for line in lines:
        if not line.startswith("|"):
            break
        out.append([c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))])
    return out


def test_the_protocols_copy_of_the_keys_and_the_docs_tables_are_current():
    assert keys_gen(["--check"]) == 0


def test_names_keys_and_noise_come_from_the_descriptions():
    assert SENSOR_NAMES == tuple(REGISTRY) == tuple(s.name for s in builtin())
    assert list(SENSOR_FIELDS) == [k.name for s in builtin() for k in s.keys]
    assert set(DEFAULT_NOISE) == {s.name for s in builtin() if s.noise is not None}


def test_the_spec_tables_follow_the_descriptions():
    spec = (ROOT / "protocol" / "SPEC.md").read_text()
    sense = rows(spec, "| key | type | unit |")
    assert [(r[0].strip("`"), r[1].replace("\\|", "|")) for r in sense] == [
        (k.name, k.wire) for s in builtin() for k in s.keys]
    suite = rows(spec, "| suite entry | `sense.sensors` keys |")
    mapped = {}
    for entries, keys in suite:
        for entry in re.findall(r"`(\w+)`", entries):
            found = re.findall(r"`(\w+)`", keys)
            mapped[entry] = tuple(found) if found else (entry,)
    assert mapped == {s.name: s.key_names for s in builtin()}


def test_a_use_that_names_nothing_is_an_error_naming_the_file_and_key():
    cases = [
        ({"turbidity": {"use": "no_such_module_here:SENSOR"}}, "cannot import"),
        ({"turbidity": {"use": "shoal.world.sensors.pressure"}}, "module:attr"),
        ({"turbidity": {"use": "shoal.world.sensors.pressure:NOPE"}}, "is not a"),
        ({"turbidity": {"use": "shoal.world.sensors.pressure:SENSOR"}}, "not 'turbidity'"),
        ({"turbidity": {"use": 3}}, "module:attr"),
        ({"pressure": {"use": "shoal.world.sensors.pressure:SENSOR"}}, "built-in"),
    ]
    for table, problem in cases:
        name = next(iter(table))
        with pytest.raises(ScenarioError) as err:
            SensorModel.from_config(table, [], where=WHERE)
        assert err.value.where == f"{WHERE}.{name}.use", table
        assert problem in err.value.problem, (table, err.value.problem)


def test_a_table_for_no_sensor_says_how_to_add_one():
    with pytest.raises(ScenarioError) as err:
        SensorModel.from_config({"turbidity": {"sigma": 1.0}}, [], where=WHERE)
    assert err.value.where == f"{WHERE}.turbidity"
    assert "use = \"module:attr\"" in err.value.problem


def _zeros(model, state, rng):
    return {"pressure": np.zeros(model.num_agents)}


CLASH = Sensor("depth", (SenseKey("pressure", "float|nil"),), _zeros)
LISTS = Sensor("sightings", (SenseKey("seen", "[int] (≤ 4096)"),), _zeros)


def _returns(value):
    def compute(model, state, rng):
        return {"murk": value(model.num_agents)}
    return compute


FLAT = Sensor("murk", (SenseKey("murk", "float|nil"),), _returns(lambda n: np.zeros((n, 2))))
INF = Sensor("murk", (SenseKey("murk", "float|nil"),), _returns(lambda n: np.full(n, np.inf)))
WRONG = Sensor("murk", (SenseKey("murk", "float|nil"),), _zeros)


@pytest.mark.parametrize(("attr", "problem"), [
    ("CLASH", "writes the key 'pressure', which the sensor 'pressure' writes"),
    ("LISTS", "one reading per agent"),
])
def test_a_scenarios_sensor_writes_new_keys_of_one_reading_per_agent(attr, problem):
    name = {"CLASH": "depth", "LISTS": "sightings"}[attr]
    with pytest.raises(ScenarioError) as err:
        SensorModel.from_config({name: {"use": f"test_sensors_registry:{attr}"}}, [],
                                where=WHERE)
    assert err.value.where == f"{WHERE}.{name}.use"
    assert problem in err.value.problem


@pytest.mark.parametrize(("attr", "problem"), [
    ("FLAT", "must be a float array of shape (2,)"),
    ("INF", "infinite value"),
    ("WRONG", "returned ['pressure']; its description declares ['murk']"),
])
def test_what_a_scenarios_sensor_computes_is_checked(attr, problem):
    from test_sensors_world import make_world

    from shoal.world.sensors import compute_sensors

    model, state = make_world([[10.0, 10.0, -10.0]] * 2, kinds={"auv": {"sensors": ["murk"]}},
                              sensors={"murk": {"use": f"test_sensors_registry:{attr}"}})
    with pytest.raises(ValueError, match=re.escape(problem)):
        compute_sensors(model, state, np.random.default_rng(0))
