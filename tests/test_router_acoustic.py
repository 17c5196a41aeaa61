"""Acoustic channel terms against published values and closed forms."""

import numpy as np
import pytest

from shoal.router.media import acoustic as ac


@pytest.mark.parametrize(
    ("f_khz", "expected"), [(1, 0.069), (10, 1.19), (25, 6.10), (50, 17.5), (100, 34.1)]
)
def test_thorp_published_values(f_khz, expected):
    assert ac.thorp_absorption_db_per_km(f_khz) == pytest.approx(expected, rel=0.01)


def test_thorp_low_frequency_branch_and_vectorised():
    f = np.array([0.1, 0.3, 0.5])
    alpha = ac.thorp_absorption_db_per_km(f)
    low = 0.002 + 0.11 * f[:2] ** 2 / (1 + f[:2] ** 2) + 0.011 * f[:2] ** 2
    assert alpha[:2] == pytest.approx(low)
    assert np.all(np.diff(ac.thorp_absorption_db_per_km(np.linspace(0.5, 100, 50))) > 0)


def test_transmission_loss_25khz_1km():
    assert ac.transmission_loss_db(1000.0, 25.0, 1.5) == pytest.approx(51.1, abs=0.05)


def test_transmission_loss_spreading_and_reference():
    assert ac.transmission_loss_db(1.0, 25.0) == pytest.approx(0.001 * 6.105, rel=0.01)
    # spherical spreading alone: 20 log10 d
    assert ac.transmission_loss_db(100.0, 0.5, 2.0) == pytest.approx(
        40.0 + 0.1 * ac.thorp_absorption_db_per_km(0.5)
    )


def test_urick_noise_25khz_calm():
    assert ac.ambient_noise_db_per_hz(25.0, shipping=0.5, wind_m_s=0.0) == pytest.approx(
        22.3, abs=0.1
    )


def test_noise_terms_add_in_power_and_grow_with_wind_and_shipping():
    f = 25.0
    total = 10 ** (ac.ambient_noise_db_per_hz(f, 0.5, 0.0) / 10)
    parts = sum(
        10 ** (t / 10)
        for t in (
            ac.turbulence_noise_db_per_hz(f),
            ac.shipping_noise_db_per_hz(f, 0.5),
            ac.wind_noise_db_per_hz(f, 0.0),
            ac.thermal_noise_db_per_hz(f),
        )
    )
    assert total == pytest.approx(parts)
    assert ac.ambient_noise_db_per_hz(f, 0.5, 10.0) > ac.ambient_noise_db_per_hz(f, 0.5, 0.0)
    assert ac.ambient_noise_db_per_hz(0.1, 1.0, 0) > ac.ambient_noise_db_per_hz(0.1, 0.0, 0)


def test_noise_level_adds_bandwidth():
    nl = ac.noise_level_db(25.0, 1000.0, 0.5, 0.0)
    assert nl == pytest.approx(ac.ambient_noise_db_per_hz(25.0, 0.5, 0.0) + 30.0)


def test_snr_is_sonar_equation():
    tl = ac.transmission_loss_db(1000.0, 25.0)
    assert ac.snr_db(170.0, tl, 60.0) == pytest.approx(170.0 - 51.1 - 60.0, abs=0.05)
    assert ac.received_level_db(170.0, tl) == pytest.approx(170.0 - tl)


def test_delay_1500m_at_1500m_s_is_one_second():
    assert ac.propagation_delay_s(1500.0, 1500.0) == pytest.approx(1.0)
    assert ac.propagation_delay_s(np.array([0.0, 3000.0]), 1500.0) == pytest.approx([0.0, 2.0])
