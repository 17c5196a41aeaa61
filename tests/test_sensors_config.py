"""SensorModel.from_config: defaults, overrides, and errors that name the key."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.world.kinds import KindSpec
from shoal.world.sensors import DEFAULT_NOISE, SENSOR_NAMES, NoiseSpec, SensorModel

WHERE = "scenarios/x.toml: sensors"


def kind(name: str, sensors: list[str]) -> KindSpec:
    return KindSpec.from_config(name, {"sensors": sensors}, where=f"x.toml: kinds.{name}")


def test_defaults_and_suites() -> None:
    model = SensorModel.from_config({}, [kind("auv", ["sonar", "pressure"]), kind("node", [])],
                                    where=WHERE)
    assert model.suite("auv") == {"sonar", "pressure"}
    assert model.suite("node") == frozenset()
    assert model.noise == DEFAULT_NOISE
    assert model.sonar.max_range == 50.0 and model.sonar.beams.shape == (3, 3)
    assert model.signal.detection == "gaussian"
    assert model.include_gravity is True


def test_overrides_are_read() -> None:
    table = {
        "pressure": {"sigma": 0.1, "bias": -0.2, "resolution": 0.05, "dropout": 0.01},
        "sonar": {"beams": [[0, -90], [30, 0]], "max_range": 20, "bodies": False,
                  "neighbours": 3, "step": 0.25},
        "signal": {"detection": "logistic", "range_scale": 50.0, "width": 5.0,
                   "source_level": 150.0, "los_step": 0.5},
        "chemical": {"radius": 2.0},
        "slick": {"depth": 1.0},
        "accelerometer": {"include_gravity": False},
    }
    model = SensorModel.from_config(table, {"auv": kind("auv", ["pressure"])}, where=WHERE)
    assert model.noise["pressure"] == NoiseSpec(0.1, -0.2, 0.05, 0.01)
    assert model.noise["temperature"] == DEFAULT_NOISE["temperature"]
    np.testing.assert_allclose(model.sonar.beams, [[0, 0, -1], [np.sqrt(3) / 2, 0.5, 0]],
                               atol=1e-12)
    assert (model.sonar.max_range, model.sonar.bodies, model.sonar.neighbours,
            model.sonar.step) == (20.0, False, 3, 0.25)
    assert model.signal.detection == "logistic" and model.signal.range_scale == 50.0
    assert model.signal.p_detect(np.array([50.0]))[0] == pytest.approx(0.5)
    assert (model.chemical_radius, model.slick_depth, model.include_gravity) == (2.0, 1.0, False)


def test_unknown_sensor_table_lists_the_valid_names() -> None:
    with pytest.raises(ScenarioError) as err:
        SensorModel.from_config({"sonr": {}}, [], where=WHERE)
    assert err.value.where == f"{WHERE}.sonr"
    for name in SENSOR_NAMES:
        assert name in err.value.problem


def test_unknown_sensor_in_a_kind_names_the_kind_and_lists_the_valid_names() -> None:
    bad = SimpleNamespace(name="glider", sensors=("pressure", "magnetometer"))
    with pytest.raises(ScenarioError) as err:
        SensorModel.from_config({}, [bad], where=WHERE)
    assert err.value.where == "scenarios/x.toml: kinds.glider.sensors[1]"
    assert "magnetometer" in err.value.problem and "compass" in err.value.problem


@pytest.mark.parametrize(("table", "where"), [
    ({"pressure": {"sigma": -1.0}}, "pressure.sigma"),
    ({"pressure": {"sigma": "big"}}, "pressure.sigma"),
    ({"pressure": {"dropout": 1.5}}, "pressure.dropout"),
    ({"pressure": {"resolution": float("nan")}}, "pressure.resolution"),
    ({"pressure": {"gain": 2.0}}, "pressure.gain"),
    ({"pressure": 3}, "pressure"),
    ({"collision": {"sigma": 0.1}}, "collision.sigma"),
    ({"sonar": {"beams": []}}, "sonar.beams"),
    ({"sonar": {"beams": [[0, 0], [1, 2, 3]]}}, "sonar.beams[1]"),
    ({"sonar": {"max_range": 0}}, "sonar.max_range"),
    ({"sonar": {"neighbours": 2.5}}, "sonar.neighbours"),
    ({"sonar": {"bodies": 1}}, "sonar.bodies"),
    ({"signal": {"detection": "cubic"}}, "signal.detection"),
    ({"signal": {"range_scale": 0.0}}, "signal.range_scale"),
    ({"signal": {"sigma": 1.0}}, "signal.sigma"),
    ({"chemical": {"radius": 0.0}}, "chemical.radius"),
    ({"accelerometer": {"include_gravity": "yes"}}, "accelerometer.include_gravity"),
])
def test_bad_values_name_the_key(table, where) -> None:
    with pytest.raises(ScenarioError) as err:
        SensorModel.from_config(table, [], where=WHERE)
    assert err.value.where == f"{WHERE}.{where}"


def test_not_a_table() -> None:
    with pytest.raises(ScenarioError) as err:
        SensorModel.from_config([1, 2], [], where=WHERE)
    assert err.value.where == WHERE


@pytest.mark.parametrize(("path", "value"), [
    ("noise.pressure.sigma", -0.1), ("noise.sonar.dropout", 2.0), ("noise.flow.bias", np.nan),
    ("sonar.max_range", 0.0), ("signal.detection", "cubic"), ("signal.range_scale", -1.0),
    ("chemical_radius", 0.0),
])
def test_replacing_a_parameter_with_a_bad_value_fails_at_once(path, value) -> None:
    from dataclasses import replace

    model = SensorModel.from_config({}, [], where=WHERE)
    parts = path.split(".")
    with pytest.raises(ValueError):
        if parts[0] == "noise":
            spec = replace(model.noise[parts[1]], **{parts[2]: value})
            replace(model, noise={**model.noise, parts[1]: spec})
        elif len(parts) == 2:
            replace(model, **{parts[0]: replace(getattr(model, parts[0]), **{parts[1]: value})})
        else:
            replace(model, **{parts[0]: value})
