"""Key builders and id parsing."""

import pytest

from shoal.errors import ProtocolError
from shoal.protocol import keys


def test_per_agent_keys_put_the_stream_first():
    assert keys.sense("demo", 3) == "shoal/demo/sense/3"
    assert keys.act("demo", 0) == "shoal/demo/act/0"
    assert keys.alive("demo", 12) == "shoal/demo/alive/12"
    assert keys.eval_("demo", 1) == "shoal/demo/eval/1"
    assert keys.act_wildcard("demo") == "shoal/demo/act/*"
    assert keys.alive_wildcard("demo") == "shoal/demo/alive/*"


def test_world_keys():
    assert keys.join("s") == "shoal/s/world/join"
    assert keys.state("s") == "shoal/s/world/state"
    assert keys.ctl("s") == "shoal/s/world/ctl"
    assert keys.metrics("s") == "shoal/s/metrics"
    assert keys.links("s") == "shoal/s/router/links"


@pytest.mark.parametrize("sim", ["", "a/b", "a*", "x" * 65, "sp ace"])
def test_bad_simulation_names_are_rejected(sim):
    with pytest.raises(ProtocolError, match="simulation name"):
        keys.prefix(sim)


def test_parse_id_round_trips():
    for i in (0, 7, 2**31 - 1):
        assert keys.parse_id(keys.act("demo", i), "act") == i


@pytest.mark.parametrize("key", ["shoal/d/act/abc", "shoal/d/act/-1", "shoal/d/act/007",
                                 "shoal/d/act/", "shoal/d/act/99999999999", "act",
                                 "shoal/d/act/١٢"])
def test_parse_id_rejects_bad_ids(key):
    with pytest.raises(ProtocolError, match="key"):
        keys.parse_id(key, "act")


def test_parse_id_checks_the_stream():
    with pytest.raises(ProtocolError, match="expected a act/<id> key"):
        keys.parse_id("shoal/d/sense/3", "act")
    with pytest.raises(ProtocolError, match="not a per-agent stream"):
        keys.parse_id("shoal/d/world/3")


def test_agent_id_must_be_a_non_negative_int():
    with pytest.raises(ProtocolError, match="agent id"):
        keys.act("demo", -1)
    with pytest.raises(ProtocolError, match="agent id"):
        keys.sense("demo", True)


HOSTILE = ["shoal/d/alive/07", "shoal/d/alive/٠", "shoal/d/alive/²", "shoal/d/alive/+7",
           "shoal/d/alive/ 7", "shoal/d/alive/7 ", "shoal/d/alive/7\n", "shoal/d/alive/0x7",
           "shoal/d/alive/7.0", "shoal/d/alive/1_0", "shoal/d/alive/00", "shoal/d/alive/７",
           "shoal/d/alive/2147483648", "shoal/d/alive/" + "9" * 400]


@pytest.mark.parametrize("key", HOSTILE)
def test_hostile_token_keys_name_no_agent(key):
    """``int()`` reads all of these as ids (``alive/07`` as 7, ``alive/٠`` as 0): never again."""
    with pytest.raises(ProtocolError, match="agent id"):
        keys.parse_id(key, "alive")
    assert keys.id_or_none(key, "alive") is None


def test_every_role_parses_tokens_with_the_one_parser():
    from shoal.world.runtime.roster import Roster

    roster = Roster(["explorer"] * 8, on_death=lambda i: None)
    roster.join("explorer", 7)
    roster.join("explorer", 0)

    class Sample:
        def __init__(self, key, kind):
            self.key_expr, self.kind = key, kind

    roster.on_liveliness(Sample("shoal/d/alive/7", "PUT"))
    roster.on_liveliness(Sample("shoal/d/alive/0", "PUT"))
    for key in HOSTILE:
        roster.on_liveliness(Sample(key, "PUT"))
        roster.on_liveliness(Sample(key, "DELETE"))
    assert roster.live_ids() == [0, 7]
    assert keys.world_alive("d") == "shoal/d/world/alive"
