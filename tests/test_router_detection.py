"""Bit and packet error rates, Eb/N0 conversion and Rician fading."""

import numpy as np
import pytest
from scipy.special import erfc

from shoal.router import detection as dt
from shoal.router import keyed


def test_ebn0_conversion():
    assert dt.ebn0_db_from_snr_db(10.0, 5000.0, 1000.0) == pytest.approx(10 + 10 * np.log10(5))


def test_ber_closed_forms():
    gamma = np.array([0.5, 1.0, 4.0, 10.0])
    assert dt.ber_bpsk(gamma) == pytest.approx(0.5 * erfc(np.sqrt(gamma)))
    assert dt.ber_bfsk(gamma) == pytest.approx(0.5 * np.exp(-gamma / 2))
    # textbook point: BPSK at Eb/N0 = 9.6 dB gives BER ~ 1e-5
    assert dt.bit_error_rate("bpsk", 9.6) == pytest.approx(1e-5, rel=0.1)
    assert dt.bit_error_rate("bfsk", -100.0) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        dt.bit_error_rate("qam", 3.0)


def test_packet_error():
    assert dt.packet_error_probability(0.0, 1000) == 0.0
    assert dt.packet_error_probability(0.5, 1) == pytest.approx(0.5)
    assert dt.packet_error_probability(1e-3, 100) == pytest.approx(1 - (1 - 1e-3) ** 100)
    assert dt.packet_error_probability(1e-12, 100) == pytest.approx(1e-10, rel=1e-6)


def test_box_muller_normals():
    h = keyed.reception_words(keyed.frame_words(keyed.seed_word(3), 1, np.arange(200_000)), 5)
    n1, n2 = dt.normals_from_uniforms(keyed.uniform(h, 0), keyed.uniform(h, 1))
    for n in (n1, n2):
        assert abs(n.mean()) < 0.01 and abs(n.std() - 1) < 0.01
    assert abs(np.corrcoef(n1, n2)[0, 1]) < 0.01


@pytest.mark.parametrize("k_factor", [0.0, 1.0, 10.0])
def test_rician_gain_has_unit_mean_and_right_spread(k_factor):
    rng = np.random.default_rng(0)
    n1, n2 = rng.standard_normal((2, 400_000))
    g = dt.rician_power_gain(k_factor, n1, n2)
    assert g.mean() == pytest.approx(1.0, abs=0.01)
    # variance of |h|^2 for Rician with unit mean: (2K + 1) / (K + 1)^2
    assert g.var() == pytest.approx((2 * k_factor + 1) / (k_factor + 1) ** 2, rel=0.03)


def test_no_fading_is_zero_db():
    assert np.all(dt.fading_gain_db(np.inf, np.full(3, 0.3), np.full(3, 0.7)) == 0.0)
