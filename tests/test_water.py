"""The water column: TEOS-10 (gsw) agreement, profiles, the precomputed table, config errors."""

from __future__ import annotations

import gsw
import numpy as np
import pytest
from reference.water import lookup_numpy

from shoal.errors import ScenarioError
from shoal.world.water import WaterModel, layer_shape

WHERE = "scenarios/t.toml: water"


def uniform(temperature: float, salinity: float = 35.0, **extra) -> WaterModel:
    table = {
        "temperature_surface": temperature,
        "temperature_deep": temperature,
        "salinity_surface": salinity,
        "salinity_deep": salinity,
        **extra,
    }
    return WaterModel.from_config(table, where=WHERE)


def test_published_values_from_gsw():
    assert uniform(15.0).conductivity_at([0.0])[0] == pytest.approx(42.9, abs=0.05)
    assert uniform(15.0).pressure_dbar_at([-100.0])[0] == pytest.approx(100.58, abs=0.005)
    w10 = uniform(10.0)
    assert w10.density_at([-100.0])[0] == pytest.approx(1027.4, abs=0.05)
    assert w10.sound_speed_at([-100.0])[0] == pytest.approx(1491.4, abs=0.1)


def test_surface_values_exactly_gsw():
    w = uniform(15.0)
    assert w.pressure_dbar_at([0.0])[0] == pytest.approx(0.0, abs=1e-9)
    assert w.conductivity_at([0.0])[0] == pytest.approx(gsw.C_from_SP(35, 15, 0), rel=1e-12)


def direct(w: WaterModel, z: np.ndarray) -> dict[str, np.ndarray]:
    """Independent TEOS-10 evaluation of the model's water column."""
    t, sp = w.temperature_at(z), w.salinity_at(z)
    p = gsw.p_from_z(z, w.latitude)
    sa = gsw.SA_from_SP(sp, p, w.longitude, w.latitude)
    ct = gsw.CT_from_t(sa, t, p)
    return {
        "density": gsw.rho(sa, ct, p),
        "pressure": p,
        "conductivity": gsw.C_from_SP(sp, t, p),
        "sound_speed": gsw.sound_speed(sa, ct, p),
    }


@pytest.mark.parametrize("profile", ["tanh", "linear"])
def test_table_agrees_with_direct_gsw_through_the_thermocline(profile):
    w = WaterModel.from_config(
        {
            "profile": profile,
            "temperature_surface": 22.0,
            "temperature_deep": 6.0,
            "mixed_layer_depth": 15.0,
            "thermocline_thickness": 10.0,
            "salinity_surface": 33.0,
            "salinity_deep": 35.5,
            "latitude": -33.9,
            "max_depth": 120.0,
        },
        where=WHERE,
    )
    z = -np.random.default_rng(3).uniform(0.0, 150.0, 2000)  # some beyond the table
    want = direct(w, z)
    assert np.allclose(w.density_at(z), want["density"], rtol=2e-7, atol=0)
    assert np.allclose(w.pressure_dbar_at(z), want["pressure"], rtol=1e-6, atol=1e-6)
    assert np.allclose(w.conductivity_at(z), want["conductivity"], rtol=2e-5, atol=0)
    assert np.allclose(w.sound_speed_at(z), want["sound_speed"], rtol=2e-6, atol=0)
    # temperature against the closed-form profile itself
    d = -z
    s = layer_shape(d, 15.0, 10.0, profile)
    assert np.allclose(w.temperature_at(z), 22.0 - 16.0 * s, atol=2e-3)


def test_thermocline_shape():
    w = WaterModel.from_config(
        {"temperature_surface": 20.0, "temperature_deep": 8.0, "mixed_layer_depth": 10.0,
         "thermocline_thickness": 20.0, "profile": "linear"},
        where=WHERE,
    )
    t = w.temperature_at(np.array([0.0, -5.0, -10.0, -20.0, -30.0, -80.0]))
    assert np.allclose(t, [20.0, 20.0, 20.0, 14.0, 8.0, 8.0], atol=1e-9)
    tanh = WaterModel.from_config(
        {"temperature_surface": 20.0, "temperature_deep": 8.0, "mixed_layer_depth": 10.0,
         "thermocline_thickness": 20.0},
        where=WHERE,
    )
    t = tanh.temperature_at(np.array([0.0, -10.0, -20.0, -30.0, -200.0]))
    assert t[0] == pytest.approx(20.0, abs=1e-2)
    assert t[2] == pytest.approx(14.0, abs=1e-6)  # the centre is half way
    assert 19.5 < t[1] < 20.0 and 8.0 < t[3] < 8.5  # 2 %–98 % inside the layer
    assert t[4] == pytest.approx(8.0, abs=1e-9)
    assert np.all(np.diff(tanh.temperature_at(-np.linspace(0, 100, 500))) <= 0)


def test_cast_profiles_and_above_surface():
    w = WaterModel.from_config(
        {"temperature_profile": [[0, 20], [50, 10], [100, 4]],
         "salinity_profile": [[0, 34], [100, 35]]},
        where=WHERE,
    )
    assert w.temperature_at([-25.0, -75.0, -300.0]) == pytest.approx([15.0, 7.0, 4.0], abs=1e-9)
    assert w.salinity_at([-50.0])[0] == pytest.approx(34.5, abs=1e-9)
    # above the sea surface: surface values
    assert w.density_at([2.0])[0] == w.density_at([0.0])[0]


def test_fixed_sound_speed():
    w = WaterModel.from_config({"sound_speed": 1500.0}, where=WHERE)
    assert np.all(w.sound_speed_at(np.array([0.0, -50.0, -900.0])) == 1500.0)


def test_deepest_sets_the_table_and_deeper_points_stay_exact():
    w = WaterModel.from_config({}, where=WHERE, deepest=48.0)
    assert w.max_depth == pytest.approx(58.0)
    z = np.array([-57.95, -70.0, -3000.0])
    assert np.allclose(w.density_at(z), direct(w, z)["density"], rtol=1e-9)


def test_wind_and_defaults():
    w = WaterModel.from_config({"wind": [5.0, -2.0]}, where=WHERE)
    assert list(w.wind) == [5.0, -2.0]
    assert w.current.is_still
    assert np.all(w.current_at(np.zeros((4, 3)), 3.0) == 0.0)


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"temperature_surfac": 3}, "temperature_surfac"),
        ({"latitude": 91}, "latitude"),
        ({"salinity_deep": "salty"}, "salinity_deep"),
        ({"profile": "cubic"}, "profile"),
        ({"wind": [1, 2, 3]}, "wind"),
        ({"temperature_profile": [[10, 5], [5, 4]]}, "temperature_profile"),
        ({"sound_speed": -1}, "sound_speed"),
        ({"current": {"kind": "swirl"}}, "current.kind"),
        ({"current": {"kind": "constant", "velocity": [1, 2]}}, "current.velocity"),
        ({"current": {"kind": "grid"}}, "current.velocities"),
        ({"current": {"kind": "grid", "generate": "random"}}, "current.generate"),
        ({"current": {"vortex": {"core_radius": 0}}}, "current.vortex.core_radius"),
        ({"max_depth": float("nan")}, "max_depth"),
    ],
)
def test_config_errors_name_the_key(table, key):
    with pytest.raises(ScenarioError) as err:
        WaterModel.from_config(table, where=WHERE)
    assert err.value.where == f"{WHERE}.{key}"


@pytest.mark.parametrize("name", ["temperature", "salinity", "pressure", "density",
                                  "conductivity", "sound_speed"])
def test_compiled_lookup_equals_the_numpy_reference(name):
    """The compiled table lookup gives the numpy reference's values bit for bit, everywhere:
    above the surface, inside the table, on its last row and below it (computed directly)."""
    water = WaterModel(max_depth=40.0, table_step=0.1)
    rng = np.random.default_rng(7)
    z = np.concatenate([rng.uniform(-48.0, 3.0, 300),
                        [0.0, 2.0, -40.0, -40.0 - 1e-9, -39.95, -0.7, -45.0]])
    assert np.array_equal(water._lookup(name, z), lookup_numpy(water, name, z))
    grid = rng.uniform(-45.0, 0.0, (5, 7))  # any shape
    assert np.array_equal(water._lookup(name, grid), lookup_numpy(water, name, grid))
    column = rng.uniform(-45.0, 0.0, (9, 3))[:, 2]  # a strided view, as pos[:, 2] is
    assert np.array_equal(water._lookup(name, column), lookup_numpy(water, name, column))
