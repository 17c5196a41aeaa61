"""The paper's behaviours on hand-made readings: Supporter rules (i)-(iii), Explorer."""

import math

import numpy as np
import pytest

from shoal.agents.behaviour import AgentInfo, Reading
from shoal.agents.explorer import Explorer
from shoal.agents.navigation import (
    DBAR_PER_METRE,
    body_to_world,
    dot,
    norm,
    range_from_level,
    world_to_body,
)
from shoal.agents.supporter import Supporter
from shoal.world.sensors.signal import SignalSpec


def info(agent_id=1, kind="supporter", dt=0.01, **params):
    return AgentInfo(id=agent_id, kind=kind, sim="t", pos=(0.0, 0.0, -10.0), heading=0.0,
                     dt=dt, tick=0, mode="lockstep", sensors=(), params=params)


def level(distance):
    """The noise-free received level the world's signal model gives at ``distance``."""
    return float(SignalSpec().strength(np.array([distance]))[0])


def supporter(**params):
    b = Supporter()
    b.bind(info(smoothing=1.0, **params))
    return b


def signal_reading(tick, direction, distance, compass=90.0, **extra):
    sensors = {"compass": compass, "compass_pitch": 0.0, "pressure": 10.0,
               "sonar": [50.0, 50.0, 20.0, 50.0, 50.0],
               "signal_id": [0], "signal_dir": [list(direction)],
               "signal_strength": [level(distance)]}
    sensors.update(extra)
    return Reading(1, tick, tick * 0.01, sensors)


def lost_reading(tick, compass):
    return Reading(1, tick, tick * 0.01, {
        "compass": compass, "compass_pitch": 0.0, "pressure": 10.0,
        "sonar": [50.0, 50.0, 20.0, 50.0, 50.0],
        "signal_id": [], "signal_dir": [], "signal_strength": []})


# -- the range estimate -----------------------------------------------------------------------
@pytest.mark.parametrize("distance", [1.5, 5.0, 10.0, 37.0, 100.0, 900.0])
def test_range_from_level_inverts_the_worlds_signal_law(distance):
    assert range_from_level(level(distance)) == pytest.approx(distance, rel=1e-6)


def test_range_from_level_clamps_at_one_metre():
    assert range_from_level(171.0) == 1.0


# -- Supporter rules --------------------------------------------------------------------------
DIRECTION = (0.6, 0.8, 0.0)


def test_supporter_approaches_when_far():
    b = supporter(range=10.0, tolerance=1.0, thrust=0.5)
    action = b.act(signal_reading(1, DIRECTION, 20.0))
    assert action.thrust == pytest.approx((0.3, 0.4, 0.0))
    assert b.state == "approach"


def test_supporter_retreats_when_near():
    b = supporter(range=10.0, tolerance=1.0, thrust=0.5)
    action = b.act(signal_reading(1, DIRECTION, 5.0))
    assert action.thrust == pytest.approx((-0.3, -0.4, 0.0))
    assert b.state == "retreat"


def test_supporter_holds_within_the_tolerance_band():
    b = supporter(range=10.0, tolerance=1.0)
    for distance in (9.2, 10.0, 10.8):
        assert b.act(signal_reading(1, DIRECTION, distance)).thrust == (0.0, 0.0, 0.0)
    assert b.state == "hold"


def test_sphere_variant_moves_orthogonally_in_the_band():
    b = supporter(range=10.0, tolerance=1.0, thrust=0.5, variant="sphere")
    for tick in range(1, 50):
        thrust = b.act(signal_reading(tick, DIRECTION, 10.3)).thrust
        assert norm(thrust) == pytest.approx(0.5)
        assert dot(thrust, DIRECTION) == pytest.approx(0.0, abs=1e-9)
    assert b.state == "orbit"


def test_sphere_variant_still_obeys_rules_i_and_ii():
    b = supporter(range=10.0, tolerance=1.0, thrust=0.5, variant="sphere")
    assert dot(b.act(signal_reading(1, DIRECTION, 30.0)).thrust, DIRECTION) == pytest.approx(0.5)
    assert dot(b.act(signal_reading(2, DIRECTION, 3.0)).thrust, DIRECTION) == pytest.approx(-0.5)


def test_lost_signal_keeps_the_last_world_direction():
    b = supporter(range=10.0, thrust=0.5)
    b.act(signal_reading(1, (1.0, 0.0, 0.0), 20.0, compass=90.0))  # facing east: Explorer east
    thrust = b.act(lost_reading(2, compass=0.0)).thrust            # now facing north
    assert thrust == pytest.approx((0.0, -0.5, 0.0), abs=1e-12)    # east is to the right
    assert b.state == "lost"


def test_extra_thrust_variant_follows_the_last_direction_harder():
    b = supporter(range=10.0, thrust=0.5, extra_thrust=True, extra_thrust_level=1.0)
    b.act(signal_reading(1, DIRECTION, 20.0))
    assert b.act(lost_reading(2, compass=90.0)).thrust == pytest.approx((0.6, 0.8, 0.0))


def test_lost_before_any_signal_holds():
    b = supporter()
    assert b.act(lost_reading(1, compass=90.0)).thrust == (0.0, 0.0, 0.0)
    assert b.state == "searching"


def test_supporter_follows_the_strongest_emitter_or_its_target():
    b = supporter(range=10.0, thrust=1.0)
    reading = Reading(1, 1, 0.01, {
        "compass": 90.0, "signal_id": [0, 5],
        "signal_dir": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        "signal_strength": [level(30.0), level(20.0)]})
    assert b.act(reading).thrust == pytest.approx((0.0, 1.0, 0.0))
    b = supporter(range=10.0, thrust=1.0, target=0)
    assert b.act(reading).thrust == pytest.approx((1.0, 0.0, 0.0))


def test_supporter_keeps_off_the_seabed():
    b = supporter(range=10.0, thrust=0.5, min_altitude=1.5)
    reading = signal_reading(1, (0.0, 0.0, -1.0), 20.0, sonar=[50.0, 50.0, 1.0, 50.0, 50.0])
    assert b.act(reading).thrust[2] == pytest.approx(0.5)


def test_supporter_smooths_its_range_estimate():
    b = Supporter()
    b.bind(info(range=10.0, smoothing=0.5))
    b.act(signal_reading(1, DIRECTION, 20.0))
    b.act(signal_reading(2, DIRECTION, 10.0))
    assert b.estimate == pytest.approx(15.0)


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="params.variant"):
        supporter(variant="spiral")
    with pytest.raises(ValueError, match="params.range"):
        supporter(range="far")
    with pytest.raises(ValueError, match="params.extra_thrust"):
        supporter(extra_thrust="yes")


# -- frames -----------------------------------------------------------------------------------
def test_body_world_round_trip_and_nose_direction():
    h, p = 0.7, 0.2
    nose = body_to_world((1.0, 0.0, 0.0), h, p)
    assert nose == pytest.approx((math.cos(h) * math.cos(p), math.sin(h) * math.cos(p),
                                  math.sin(p)))
    v = (0.3, -1.2, 0.5)
    assert world_to_body(body_to_world(v, h, p), h, p) == pytest.approx(v)


# -- Explorer ---------------------------------------------------------------------------------
def slope_reading(tick, slope, compass, depth=15.0, floor=-20.0):
    """Seabed z = floor + slope * (metres ahead along the heading), agent level at ``depth``."""
    c = math.cos(math.radians(45.0))
    down = -depth - floor
    ahead_down = down / (c + slope * c)
    return Reading(0, tick, tick * 0.01, {
        "pressure": depth * DBAR_PER_METRE, "compass": compass, "compass_pitch": 0.0,
        "sonar": [50.0, ahead_down, down, 50.0, 50.0]})


def explorer(**params):
    b = Explorer()
    b.bind(info(0, "explorer", smoothing=1.0, **params))
    return b


def test_explorer_climbs_when_the_seabed_rises_ahead():
    b = explorer()
    action = b.act(slope_reading(1, 0.1, compass=90.0))
    assert b.slope == pytest.approx(0.1)
    assert action.thrust[0] > 0.5 and action.fins == (0.0, 0.0)
    assert action.emit is True
    assert b.state == "climb"


def test_explorer_turns_when_the_seabed_falls_ahead():
    b = explorer()
    action = b.act(slope_reading(1, -0.1, compass=270.0))
    assert action.fins[0] != 0.0
    assert b.state == "turn"


def test_explorer_rests_on_a_summit_after_a_full_turn():
    b = explorer(rest=1.0)
    for tick in range(0, 40):
        b.act(slope_reading(tick, -0.05, compass=(tick * 10.0) % 360.0))
    assert b.state == "summit"
    assert b.act(slope_reading(41, -0.05, compass=0.0)).thrust[0] == 0.0


def test_explorer_holds_its_altitude():
    b = explorer(altitude=3.0)
    deep = b.act(slope_reading(1, 0.0, compass=90.0, depth=15.0, floor=-16.0))
    assert deep.thrust[2] > 0.0  # 1 m above the seabed: rise
    b = explorer(altitude=3.0)
    high = b.act(slope_reading(1, 0.0, compass=90.0, depth=5.0, floor=-16.0))
    assert high.thrust[2] < 0.0  # 11 m above: sink


def seabed(x, y):
    """A hand-made hill: 12 m high at (40, 25) over a -30 m plain."""
    return -30.0 + 12.0 * math.exp(-((x - 40.0) ** 2 + (y - 25.0) ** 2) / (2 * 20.0 ** 2))


def echo(x, y, z, heading, elevation, max_range=50.0):
    """Range along a beam to the hand-made seabed, by marching (0.05 m steps)."""
    dx = math.cos(elevation) * math.cos(heading)
    dy = math.cos(elevation) * math.sin(heading)
    dz = math.sin(elevation)
    r = 0.0
    while r < max_range:
        r += 0.05
        if z + r * dz <= seabed(x + r * dx, y + r * dy):
            return r
    return max_range


def test_explorer_climbs_a_hand_made_hill_to_its_top():
    """Kinematic stand-in for the world: speed from thrust, turn rate from fins."""
    b = Explorer()
    b.bind(info(0, "explorer", dt=0.1))
    x, y, z, heading = 0.0, 0.0, -25.0, math.radians(200.0)  # facing away from the hill
    dt = 0.1
    for tick in range(6000):
        bearing = (90.0 - math.degrees(heading)) % 360.0
        reading = Reading(0, tick, tick * dt, {
            "pressure": -z * DBAR_PER_METRE, "compass": bearing, "compass_pitch": 0.0,
            "sonar": [echo(x, y, z, heading, 0.0), echo(x, y, z, heading, -math.pi / 4),
                      echo(x, y, z, heading, -math.pi / 2), 50.0, 50.0]})
        action = b.act(reading)
        forward, _, up = action.thrust
        speed = 1.5 * forward
        heading += 0.5 * action.fins[0] * speed * dt
        x += speed * math.cos(heading) * dt
        y += speed * math.sin(heading) * dt
        z = min(z + 0.5 * up * dt, -0.5)
    assert math.hypot(x - 40.0, y - 25.0) < 5.0
    assert b.state in ("summit", "turn", "climb")
    assert z - seabed(x, y) == pytest.approx(3.0, abs=1.5)  # ~3 m above the seabed


def test_relay_forwards_downhill_once_and_the_gateway_counts_hops():
    from shoal.agents.behaviour import AgentInfo, Reading, Rx
    from shoal.agents.relay import BEACON, REPORT, Gateway, Relay, pack_frame, unpack_frame

    def info(i):
        return AgentInfo(id=i, kind="node", sim="s", pos=(0.0, 0.0, -20.0), heading=0.0,
                         dt=0.01, tick=0, mode="lockstep", sensors=(), params={"gap": 0.0})

    def rx(src, data, snr=20.0, corrupted=False):
        return Rx(src=src, frame=1, medium="acoustic", data=data, time_sent=0.0, time=0.1,
                  snr_db=snr, level_db=80.0, corrupted=corrupted)

    node = Relay()
    node.bind(info(8))  # id 8: its first report is due at t = 0 (reports are staggered by id)
    node.on_message(rx(2, pack_frame(BEACON, 2, 1, 0, 2), snr=3.0))  # too weak to route by
    assert node.level == 255
    node.on_message(rx(1, pack_frame(BEACON, 1, 1, 0, 1)))  # a level-1 neighbour: we are 2
    assert node.level == 2
    node.act(Reading(8, 0, 0.0, {"temperature": 12.5, "pressure": 20.0}))
    sent = [unpack_frame(t.data) for t in node.messages()]
    assert [f[:5] for f in sent] == [(REPORT, 8, 0, 0, 2)] and sent[0][5] == 12.5
    far = pack_frame(REPORT, 5, 7, 1, 3, 11.0, 30.0)  # from level 3: farther away
    node.on_message(rx(5, far))
    node.on_message(rx(4, far))  # the same report again: forwarded once only
    node.on_message(rx(1, pack_frame(REPORT, 6, 0, 1, 1)))  # from nearer the gateway: not ours
    node.on_message(rx(5, far, corrupted=True))
    node.on_message(rx(5, b"short"))
    node.act(Reading(8, 1, 0.01, {}))
    assert [unpack_frame(t.data)[:5] for t in node.messages()] == [(REPORT, 5, 7, 2, 2)]
    assert node.messages() == [] and node.evaluate()["forwarded"] == 1
    gateway = Gateway()
    gateway.bind(info(0))
    gateway.act(Reading(0, 0, 0.0, {}))
    assert [unpack_frame(t.data)[:5] for t in gateway.messages()] == [(BEACON, 0, 1, 0, 0)]
    gateway.on_message(rx(3, pack_frame(REPORT, 5, 7, 2, 1)))
    gateway.on_message(rx(2, pack_frame(REPORT, 5, 7, 3, 1)))
    gateway.on_message(rx(1, pack_frame(REPORT, 1, 0, 0, 1)))
    report = gateway.evaluate()
    assert report["received"] == 2 and report["origins"] == 2 and report["max_hops"] == 3
