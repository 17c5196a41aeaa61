"""Optical link: Beer–Lambert attenuation and beam spreading closed forms."""

import numpy as np
import pytest

from shoal.router.media import optical as op


def test_beer_lambert_closed_form():
    d = np.array([0.0, 1.0, 10.0, 30.0])
    assert op.beer_lambert_fraction(d, 0.15) == pytest.approx(np.exp(-0.15 * d))
    assert op.beer_lambert_fraction(10.0, 2.0) == pytest.approx(np.exp(-20.0))


def test_beam_capture_is_cone_geometry():
    a = 0.01
    r0 = np.sqrt(a / np.pi)
    d, theta = 20.0, 0.5
    expected = a / (np.pi * (r0 + d * np.tan(theta / 2)) ** 2)
    assert op.beam_capture_fraction(d, theta, a) == pytest.approx(expected)
    assert op.beam_capture_fraction(0.0, theta, a) == pytest.approx(1.0)


def test_received_power_and_water_types():
    p = op.received_power_w(10.0, 2.0, 0.3, 0.4, 0.01)
    assert p == pytest.approx(
        2.0 * np.exp(-3.0) * op.beam_capture_fraction(10.0, 0.4, 0.01)
    )
    far = [op.received_power_w(20.0, 1.0, op.WATER_TYPE_ATTENUATION_PER_M[w], 0.5, 0.01)
           for w in ("clear_ocean", "coastal", "harbour")]
    assert far[0] > far[1] > far[2]
    assert np.all(np.diff(op.received_power_w(np.linspace(0, 100, 50), 1.0, 0.15, 0.5, 0.01)) < 0)


def test_power_db_and_delay():
    assert op.power_db_re_1w(1e-3) == pytest.approx(-30.0)
    assert op.optical_delay_s(op.SPEED_OF_LIGHT_IN_WATER_M_S) == pytest.approx(1.0)
