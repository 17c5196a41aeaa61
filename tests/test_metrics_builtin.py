"""The built-in metrics through the analyzer core, on hand-made bus messages."""

import math

import numpy as np
import pytest

from shoal import protocol
from shoal.analyzer.context import Setup
from shoal.analyzer.core import AnalyzerCore
from shoal.analyzer.metrics import Metric, load_metrics, resolve
from shoal.errors import ScenarioError

KINDS = ["explorer", "supporter"]


def setup(n_sup=4, metrics=None, cycle=0.01, rng=10.0):
    kinds = ("explorer",) + ("supporter",) * n_sup
    params = ({"emit": True},) + ({"range": rng},) * n_sup
    return Setup(sim="t", agent_kinds=kinds, agent_params=params, cycle=cycle,
                 origin=(0.0, 0.0), size=(100.0, 100.0), depth=40.0, metrics=metrics or {})


def state(tick, pos, alive=None, kind=None, dt=0.01):
    pos = np.asarray(pos, dtype=np.float64)
    n = pos.shape[0]
    kind = np.array([0] + [1] * (n - 1)) if kind is None else np.asarray(kind)
    alive = np.ones(n, bool) if alive is None else np.asarray(alive, bool)
    return protocol.encode("state", {
        "v": 1, "tick": tick, "time": tick * dt, "n": n, "kinds": KINDS,
        "kind": kind.astype("<i2").tobytes(), "pos": pos.astype("<f8").tobytes(),
        "vel": np.zeros((n, 3)).tobytes(), "heading": np.zeros(n).tobytes(),
        "battery": np.ones(n).tobytes(), "alive": alive.astype("u1").tobytes(),
        "emitting": np.zeros(n, "u1").tobytes()})


def eval_msg(i, tick, params):
    return protocol.encode("eval", {"v": 1, "id": i, "tick": tick, "params": params})


def links_msg(tick, src, dst, delivered, dt=0.01):
    return protocol.encode("links", {
        "v": 1, "tick": tick, "time": tick * dt,
        "src": np.asarray(src, "<i4").tobytes(), "dst": np.asarray(dst, "<i4").tobytes(),
        "snr_db": np.zeros(len(src)).tobytes(),
        "delivered": np.asarray(delivered, "u1").tobytes()})


POS = [[50.0, 50.0, -10.0], [60.0, 50.0, -10.0], [50.0, 55.0, -10.0], [50.0, 50.0, -30.0],
       [50.0, 50.0, -2.0]]  # ratios 1.0, 0.5, 2.0, 0.8


def test_alive_counts_per_kind_and_tokens():
    core = AnalyzerCore(setup())
    r = core.state(state(0, POS, alive=[1, 1, 0, 1, 0]))
    assert r.values["alive"] == 3
    assert r.values["alive.explorer"] == 1
    assert r.values["alive.supporter"] == 2
    assert r.values["alive.tokens"] is None
    core.token(0, True)
    core.token(3, True)
    core.token(3, False)
    assert core.state(state(1, POS)).values["alive.tokens"] == 1


def test_range_ratio_per_supporter_mean_and_closest():
    core = AnalyzerCore(setup(metrics={"use": ["range_ratio"], "range_ratio": {"after": 0.0}}))
    v = core.state(state(0, POS)).values
    assert [v[f"range_ratio.{i}"] for i in range(1, 5)] == pytest.approx([1.0, 0.5, 2.0, 0.8])
    assert v["range_ratio.mean"] == pytest.approx(np.mean([1.0, 0.5, 2.0, 0.8]))
    assert v["range_ratio.closest"] == pytest.approx(0.5)
    assert v["range_ratio.mean_after"] == pytest.approx(v["range_ratio.mean"])


def test_range_ratio_skips_dead_supporters_and_averages_after_the_initial_interval():
    m = {"use": ["range_ratio"], "range_ratio": {"after": 0.015}}
    core = AnalyzerCore(setup(metrics=m))
    v0 = core.state(state(1, POS)).values  # t = 0.01 < after
    assert v0["range_ratio.mean_after"] is None
    v1 = core.state(state(2, POS, alive=[1, 1, 0, 1, 1])).values
    assert v1["range_ratio.2"] is None
    assert v1["range_ratio.mean"] == pytest.approx(np.mean([1.0, 2.0, 0.8]))
    v2 = core.state(state(3, POS)).values
    assert v2["range_ratio.mean_after"] == pytest.approx(
        (np.mean([1.0, 2.0, 0.8]) + np.mean([1.0, 0.5, 2.0, 0.8])) / 2)
    assert v2["range_ratio.closest_after"] == pytest.approx((0.8 + 0.5) / 2)


def test_range_ratio_uses_a_reported_range_and_none_without_a_live_explorer():
    core = AnalyzerCore(setup(metrics={"use": ["range_ratio"]}))
    core.eval(eval_msg(1, 0, {"state": "hold", "range": 5.0}))
    v = core.state(state(0, POS)).values
    assert v["range_ratio.1"] == pytest.approx(2.0)
    v = core.state(state(1, POS, alive=[0, 1, 1, 1, 1])).values
    assert v["range_ratio.mean"] is None and v["range_ratio.1"] is None


def test_state_entropy_of_reported_states():
    core = AnalyzerCore(setup(metrics={"use": ["state_entropy"]}))
    for i, s in enumerate(["approach", "retreat", "hold", "orbit"], start=1):
        core.eval(eval_msg(i, 0, {"state": s}))
    core.eval(eval_msg(0, 0, {"state": "seek"}))
    v = core.state(state(0, POS, alive=[0, 1, 1, 1, 1])).values
    assert v["entropy.state"] == pytest.approx(2.0)  # 4 alive, 4 states
    for i in range(1, 5):
        core.eval(eval_msg(i, 1, {"state": "hold"}))
    assert core.state(state(1, POS)).values["entropy.state"] == pytest.approx(
        -(0.8 * math.log2(0.8) + 0.2 * math.log2(0.2)))


def test_state_entropy_bins_continuous_values_with_the_scenario_binning():
    m = {"use": ["state_entropy"], "state_entropy": {"bins": {"range_estimate": 2.0}}}
    core = AnalyzerCore(setup(metrics=m))
    for i, x in zip(range(1, 5), [0.5, 1.5, 2.5, 3.5], strict=True):  # two bins of width 2
        core.eval(eval_msg(i, 0, {"range_estimate": x}))
    v = core.state(state(0, POS, alive=[0, 1, 1, 1, 1])).values
    assert v["entropy.range_estimate"] == pytest.approx(1.0)
    m["state_entropy"]["bins"]["range_estimate"] = {"edges": [10.0]}
    core = AnalyzerCore(setup(metrics=m))
    for i, x in zip(range(1, 5), [0.5, 1.5, 2.5, 3.5], strict=True):
        core.eval(eval_msg(i, 0, {"range_estimate": x}))
    assert core.state(state(0, POS)).values["entropy.range_estimate"] == 0.0


def test_state_entropy_ignores_stale_reports():
    m = {"use": ["state_entropy"], "state_entropy": {"max_age": 0.05}}
    core = AnalyzerCore(setup(metrics=m))
    core.eval(eval_msg(1, 0, {"state": "a"}))
    core.eval(eval_msg(2, 0, {"state": "b"}))
    assert core.state(state(1, POS)).values["entropy.state"] == pytest.approx(1.0)
    assert core.state(state(100, POS)).values["entropy.state"] is None


def test_spatial_entropy_of_positions():
    m = {"use": ["spatial_entropy"], "spatial_entropy": {"cells": [2, 2]}}
    core = AnalyzerCore(setup(n_sup=3, metrics=m))
    pos = [[10, 10, -5], [90, 10, -5], [10, 90, -5], [90, 90, -5]]
    v = core.state(state(0, pos)).values
    assert v["spatial_entropy"] == pytest.approx(2.0)
    assert v["spatial_entropy.normalised"] == pytest.approx(1.0)
    v = core.state(state(1, [[10, 10, -5]] * 4)).values
    assert v["spatial_entropy"] == 0.0


def test_connectivity_from_router_links_within_the_window():
    m = {"use": ["connectivity"], "connectivity": {"window": 0.05}}
    core = AnalyzerCore(setup(metrics=m))
    core.links(links_msg(1, [0, 1, 3], [1, 2, 4], [1, 1, 0]))
    v = core.state(state(1, POS)).values
    assert v["connectivity.components"] == 3  # {0,1,2}, {3}, {4}
    assert v["connectivity.largest_fraction"] == pytest.approx(3 / 5)
    assert v["connectivity.edges"] == 2
    v = core.state(state(20, POS)).values  # 0.2 s later: the links fell out of the window
    assert v["connectivity.components"] == 5


def test_cycle_health_counts_ticks_per_wall_second_and_missed_ticks():
    m = {"use": ["cycle"]}
    core = AnalyzerCore(setup(metrics=m, cycle=0.01))
    for k in range(5):
        v = core.state(state(k * 2, POS), wall=100.0 + 0.01 * k).values
    assert v["cycle.ticks_per_s"] == pytest.approx(200.0)
    assert v["cycle.rate_ratio"] == pytest.approx(2.0)
    assert v["cycle.realtime_factor"] == pytest.approx(2.0)
    assert v["cycle.missed_ticks"] == 4
    core.events(protocol.encode("events", {"v": 1, "tick": 9, "time": 0.09, "events": [
        {"type": "deadline_miss", "cycle_ms": 12.0, "overrun": 0.002, "misses": 3}]}))
    assert core.state(state(10, POS), wall=100.06).values["cycle.deadline_misses"] == 3


def test_metrics_message_is_valid_and_repeats_are_skipped():
    core = AnalyzerCore(setup())
    r = core.state(state(5, POS))
    msg = protocol.decode("metrics", r.payload)
    assert msg["tick"] == 5 and msg["values"]["alive"] == 5.0
    assert core.state(state(5, POS)) is None
    assert core.state(b"\x00garbage") is None and core.rejected == 1


class Crowding(Metric):
    name = "crowding"

    def update(self, frame, ctx):
        return {"crowding": float(self.config.get("scale", 1.0)) * frame.n}


def test_a_metric_named_as_module_colon_class_is_loaded_with_its_table():
    m = {"use": ["alive", f"{__name__}:Crowding"], "crowding": {"scale": 2.0}}
    metrics = load_metrics(setup(metrics=m))
    assert [type(x).__name__ for x in metrics] == ["AliveCount", "Crowding"]
    core = AnalyzerCore(setup(metrics=m), metrics)
    assert core.state(state(0, POS)).values["crowding"] == 10.0


def test_bad_metric_configuration_names_the_key():
    with pytest.raises(ScenarioError, match=r"metrics.use\[0\]"):
        load_metrics(setup(metrics={"use": ["nonsense"]}))
    with pytest.raises(ScenarioError, match="metrics.spatial_entropy.cells"):
        load_metrics(setup(metrics={"use": ["spatial_entropy"],
                                    "spatial_entropy": {"cells": [0, 2]}}))
    with pytest.raises(ScenarioError, match="metrics.state_entropy.bins.x.width"):
        load_metrics(setup(metrics={"use": ["state_entropy"],
                                    "state_entropy": {"bins": {"x": {"width": -1}}}}))
    with pytest.raises(ScenarioError, match="metrics.connectivity.window"):
        load_metrics(setup(metrics={"connectivity": {"window": "long"}}))
    with pytest.raises(ScenarioError, match="not a shoal.analyzer.metrics.Metric"):
        resolve("shoal.analyzer.functions:shannon_entropy")


def test_default_metric_set_on_the_default_scenario():
    from shoal.scenarios import load
    core = AnalyzerCore(Setup.from_scenario(load(None)))
    n = core.setup.n_agents
    pos = np.column_stack([np.linspace(30, 90, n), np.full(n, 64.0), np.full(n, -10.0)])
    v = core.state(state(0, pos)).values
    for name in ("alive", "spatial_entropy", "range_ratio.mean", "connectivity.components",
                 "cycle.nominal_ticks_per_s", "range_ratio.10"):
        assert name in v
    assert v["alive"] == n


def test_unknown_keys_are_named():
    with pytest.raises(ScenarioError, match="metrics.connectivity.windw: unknown key"):
        load_metrics(setup(metrics={"connectivity": {"windw": 3.0}}))
    with pytest.raises(ScenarioError, match="metrics.usee: unknown key"):
        load_metrics(setup(metrics={"usee": ["alive"]}))
    with pytest.raises(ScenarioError, match="metrics.eval_interval"):
        load_metrics(setup(metrics={"eval_interval": -1}))
    assert len(load_metrics(setup(metrics={"eval_interval": 0.5}))) == 9


@pytest.mark.parametrize("name", ["explorer_supporters", "oil_spill", "realtime", "reef",
                                  "symbiosis"])
def test_every_shipped_scenario_gets_its_metrics(name):
    from shoal.scenarios import load
    assert len(load_metrics(Setup.from_scenario(load(name)))) >= 1


def test_malformed_bus_messages_are_counted_and_skipped():
    core = AnalyzerCore(setup())
    core.eval(b"\xc1")
    core.eval(protocol.encode("act", {"v": 1, "id": 1, "tick": 0}))
    core.links(b"not msgpack")
    assert core.events(b"") is None
    assert core.rejected == 4
    assert core.ctx.evals == {} and not core.ctx.links
    assert core.state(state(0, POS)).values["alive"] == 5


def test_state_entropy_restricted_to_kinds():
    m = {"use": ["state_entropy"], "state_entropy": {"kinds": ["supporter"]}}
    core = AnalyzerCore(setup(metrics=m))
    core.eval(eval_msg(0, 0, {"state": "seek"}))
    for i in range(1, 5):
        core.eval(eval_msg(i, 0, {"state": "hold"}))
    assert core.state(state(0, POS)).values["entropy.state"] == 0.0


def battery_state(tick, pos, battery, alive=None):
    msg = protocol.decode("state", state(tick, pos, alive))
    msg["battery"] = np.asarray(battery, "<f8").tobytes()
    return protocol.encode("state", msg)


def test_powered_counts_alive_agents_with_charge_per_kind():
    core = AnalyzerCore(setup(metrics={"use": ["powered"]}))
    v = core.state(battery_state(0, POS, [5.0, 0.0, 3.0, 1.0, 2.0],
                                 alive=[1, 1, 1, 0, 1])).values
    assert v["powered.explorer"] == 1 and v["powered.supporter"] == 2  # empty, dead: not
    assert v["powered.fraction"] == pytest.approx(3 / 5)
    assert v["powered.battery.supporter"] == pytest.approx((0.0 + 3.0 + 2.0) / 3)
    kinds = AnalyzerCore(setup(metrics={"use": ["powered"], "powered": {"kinds": ["supporter"]}}))
    v = kinds.state(battery_state(0, POS, [5.0, 0.0, 3.0, 1.0, 2.0])).values
    assert v["powered.fraction"] == pytest.approx(3 / 4) and "powered.explorer" not in v
    with pytest.raises(ScenarioError, match="metrics.powered.kinds: no agents of kind 'node'"):
        load_metrics(setup(metrics={"use": ["powered"], "powered": {"kinds": ["node"]}}))


def test_delivery_ratio_over_the_window_and_totals_over_the_run():
    core = AnalyzerCore(setup(metrics={"use": ["delivery"], "delivery": {"window": 0.05}}))
    v = core.state(state(0, POS)).values
    assert v["delivery.ratio"] is None and v["delivery.decided"] == 0
    core.links(links_msg(0, [0, 0, 0, 0], [1, 2, 3, 4], [1, 1, 0, 0]))
    v = core.state(state(1, POS)).values
    assert v["delivery.ratio"] == 0.5 and v["delivery.delivered"] == 2
    core.links(links_msg(1, [1], [2], [1]))
    v = core.state(state(2, POS)).values
    assert v["delivery.ratio"] == pytest.approx(3 / 5) and v["delivery.decided"] == 5
    for tick in range(3, 12):  # the window (5 ticks) forgets them, the totals do not
        v = core.state(state(tick, POS)).values
    assert v["delivery.ratio"] is None and v["delivery.delivered"] == 3


def test_coverage_is_the_area_fraction_within_radius():
    one = [[50.0, 50.0, -10.0]]
    core = AnalyzerCore(Setup(sim="t", agent_kinds=("explorer",), agent_params=({},),
                              size=(100.0, 100.0), depth=40.0,
                              metrics={"use": ["coverage"],
                                       "coverage": {"radius": 20.0, "samples": [200, 200]}}))
    v = core.state(state(0, one, kind=[0])).values
    assert v["coverage"] == pytest.approx(math.pi * 20.0**2 / 100.0**2, rel=0.01)
    v = core.state(state(1, one, alive=[0], kind=[0])).values
    assert v["coverage"] == 0.0


def test_reported_sums_each_kinds_latest_numbers():
    core = AnalyzerCore(setup(metrics={"use": ["reported"],
                                       "reported": {"params": ["received"]}}))
    assert core.state(state(0, POS)).values["reported.received.supporter"] is None
    core.eval(eval_msg(1, 0, {"received": 3}))
    core.eval(eval_msg(2, 0, {"received": 4.5}))
    core.eval(eval_msg(0, 0, {"received": "many"}))  # not a number: not added
    v = core.state(state(1, POS)).values
    assert v["reported.received.supporter"] == 7.5 and v["reported.received.explorer"] is None
    with pytest.raises(ScenarioError, match="metrics.reported.params"):
        load_metrics(setup(metrics={"use": ["reported"]}))


def test_bearing_spread_counts_sectors_round_the_leader():
    core = AnalyzerCore(setup(n_sup=4, metrics={"use": ["bearing_spread"]}))
    ring = [[50.0, 50.0, -10.0], [60.0, 50.0, -10.0], [50.0, 61.0, -10.0], [39.0, 50.0, -12.0],
            [50.0, 40.0, -5.0]]  # east, north, west, south: four of eight sectors
    v = core.state(state(0, ring)).values
    assert v["bearing_spread"] == pytest.approx(2.0)
    assert v["bearing_spread.normalised"] == pytest.approx(1.0)  # 4 followers, 4 sectors
    one_side = [[50.0, 50.0, -10.0]] + [[60.0, 50.0 + 0.1 * k, -10.0] for k in range(4)]
    v = core.state(state(1, one_side)).values
    assert v["bearing_spread"] == 0.0
    v = core.state(state(2, ring, alive=[0, 1, 1, 1, 1])).values  # no leader alive
    assert v["bearing_spread"] is None


def test_every_builtin_name_resolves_to_the_metric_of_that_name():
    from shoal.analyzer.metrics import BUILTIN, DEFAULT_USE

    assert set(DEFAULT_USE) <= set(BUILTIN)
    for name in BUILTIN:
        cls = resolve(name)
        assert issubclass(cls, Metric) and cls.name == name


def test_a_param_column_counts_changes_not_reports():
    from shoal.analyzer.context import ParamColumn

    column = ParamColumn(3)
    for time, value in ((0.1, 2.5), (0.2, 2.5), (0.3, float("nan")), (0.4, float("nan")),
                        (0.5, "searching"), (0.6, "searching"), (0.7, 3), (0.8, 3.0)):
        column.set(1, time, value)
    assert column.version == 5  # 2.5, nan, "searching", 3, 3.0: each repeat left it alone
    assert column.time[1] == 0.8 and column.number[1] == 3.0 and column.is_float[1]
