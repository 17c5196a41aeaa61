"""The [channel] table: models, defaults, sub-tables and errors naming the key."""

import math

import pytest

from shoal.errors import ScenarioError
from shoal.router.config import ChannelConfig
from shoal.router.media.acoustic import AcousticConfig
from shoal.router.media.optical import OpticalConfig

W = "scenarios/x.toml: channel"


def test_empty_is_ideal():
    cfg = ChannelConfig.from_config(None, where=W)
    assert cfg.model == "ideal" and cfg.media == ("acoustic", "optical")
    assert ChannelConfig.from_config({}, where=W).model == "ideal"


def test_sub_tables_and_inferred_model():
    cfg = ChannelConfig.from_config(
        {"acoustic": {"sound_speed": "gsw", "rician_k": 4}, "optical": {"water_type": "harbour"}},
        where=W,
    )
    assert cfg.model == "acoustic+optical"
    assert cfg.acoustic.sound_speed == "column" and cfg.acoustic.rician_k == 4.0
    assert cfg.optical.attenuation_per_m == 2.0
    assert cfg.frame_limit_bytes("acoustic") == AcousticConfig().max_frame_bytes


def test_flat_keys_for_one_medium():
    cfg = ChannelConfig.from_config({"model": "acoustic", "sound_speed": 1500, "wind_m_s": 0},
                                    where=W)
    assert cfg.acoustic == AcousticConfig(sound_speed=1500.0, wind_m_s=0.0)
    assert cfg.optical is None and cfg.media == ("acoustic",)
    assert cfg.los_engine == "terrain"
    assert ChannelConfig.from_config({"los_engine": "router", "acoustic": {}},
                                     where=W).los_engine == "router"
    cfg = ChannelConfig.from_config({"model": "acoustic", "max_frame_bytes": 16}, where=W)
    assert cfg.frame_limit_bytes("acoustic") == 16
    assert ChannelConfig.from_config({"max_frame_bytes": 9}, where=W).frame_limit_bytes("x") == 9
    cfg = ChannelConfig.from_config({"model": "optical", "attenuation_per_m": 0.3}, where=W)
    assert cfg.optical == OpticalConfig(attenuation_per_m=0.3)
    assert math.isinf(AcousticConfig().rician_k)


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"model": "radio"}, "channel.model"),
        ({"model": "acoustic", "acoustic": {"frequency_khz": "high"}}, "acoustic.frequency_khz"),
        ({"model": "acoustic", "acoustic": {"bogus": 1}}, "acoustic.bogus"),
        ({"model": "acoustic", "optical": {}}, "channel.optical"),
        ({"model": "acoustic+optical", "wind_m_s": 3}, "channel.wind_m_s"),
        ({"acoustic": {"modulation": "qam"}}, "acoustic.modulation"),
        ({"acoustic": {"sound_speed": 900}}, "acoustic.sound_speed"),
        ({"acoustic": {"sound_speed": "teos"}}, "acoustic.sound_speed"),
        ({"acoustic": {"deliver_corrupted": 1}}, "acoustic.deliver_corrupted"),
        ({"optical": {"water_type": "muddy"}}, "optical.water_type"),
        ({"optical": {"water_type": "coastal", "attenuation_per_m": 1}}, "optical.water_type"),
        ({"los_step_m": 0}, "channel.los_step_m"),
        ({"model": "acoustic", "los_engine": "gpu"}, "channel.los_engine"),
        ({"model": "acoustic", "settle_ticks": -1}, "channel.settle_ticks"),
        ({"model": "acoustic", "settle_ticks": 2.5}, "channel.settle_ticks"),
    ],
)
def test_errors_name_the_key(table, key):
    with pytest.raises(ScenarioError) as err:
        ChannelConfig.from_config(table, where=W)
    assert key in err.value.where


def test_settle_ticks_is_a_channel_key_the_router_core_takes():
    from shoal.router.core import RouterCore

    cfg = ChannelConfig.from_config({"model": "ideal", "settle_ticks": 20}, where=W)
    assert cfg.settle_ticks == 20 and ChannelConfig.from_config({}, where=W).settle_ticks == 1
    assert RouterCore(cfg, seed=1, los=None).settle_ticks == 20
    assert RouterCore(cfg, seed=1, los=None, settle_ticks=2).settle_ticks == 2  # the CLI flag
