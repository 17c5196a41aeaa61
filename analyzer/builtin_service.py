"""Built-in metrics of what a swarm delivers: power, delivery, coverage, reports, spread.

The degradation and symbiosis studies (docs/degradation.md, docs/symbiosis.md) ask how long the
nodes stay powered, how much of what is sent arrives, and how much of the seabed the swarm still
watches. ``powered`` and ``delivery`` are on by default (a few numpy calls a tick); ``coverage``
(a grid of sample points against every agent) and ``reported`` (needs the names of what to
add up) are named in ``[metrics] use``; ``bearing_spread`` (Figure 3's "spreads the team") is
on by default. docs/analyzer.md has the formulas and keys.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shoal.analyzer import functions as fn
from shoal.analyzer import kernels
from shoal.analyzer.context import Context, Setup
from shoal.analyzer.frame import Frame
from shoal.analyzer.metrics import Metric, Values
from shoal.errors import ScenarioError


def chosen_kinds(metric: Metric, setup: Setup) -> tuple[str, ...]:
    """``kinds`` of the metric's table (default: every kind of the scenario), checked."""
    present = tuple(dict.fromkeys(setup.agent_kinds))
    kinds = metric.config.get("kinds")
    if kinds is None:
        return present
    if not (isinstance(kinds, (list, tuple)) and all(isinstance(k, str) for k in kinds)):
        raise ScenarioError(f"{metric.where}.kinds", f"expected an array of kind names, got "
                            f"{kinds!r}")
    for k in kinds:
        if k not in present:
            raise ScenarioError(f"{metric.where}.kinds", f"no agents of kind {k!r} (kinds: "
                                f"{', '.join(present)})")
    return tuple(kinds)


class Powered(Metric):
    """Agents that can still act: alive with charge left (the world's own test, world/step.py).

    ``powered.<kind>`` per kind, ``powered.fraction`` of the agents of ``kinds`` (default all)
    that were in the scenario; ``powered.battery.<kind>`` the mean charge (J) of that kind's
    alive agents.
    """

    name = "powered"
    keys = ("kinds",)

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.kinds = chosen_kinds(self, setup)
        kind_of = np.array(setup.agent_kinds, dtype=object)
        self.members = {k: np.flatnonzero(kind_of == k) for k in self.kinds}
        self.total = sum(m.size for m in self.members.values())

    def update(self, frame: Frame, ctx: Context) -> Values:
        powered = frame.alive & (frame.battery > 0.0)
        values: Values = {}
        count = 0
        for kind, ids in self.members.items():
            if ids.size and ids[-1] >= frame.n:
                ids = ids[ids < frame.n]
            k = int(np.count_nonzero(powered[ids]))
            count += k
            values[f"powered.{kind}"] = float(k)
            live = ids[frame.alive[ids]]
            values[f"powered.battery.{kind}"] = float(frame.battery[live].mean()) if live.size \
                else None
        values["powered.fraction"] = count / self.total if self.total else None
        return values


class Delivery(Metric):
    """What the channel delivered, from the router's decided links (``router/links``).

    ``delivery.ratio``: delivered / decided (frame, receiver) links over the last ``window``
    simulated seconds (None when nothing was decided); ``delivery.delivered`` and
    ``delivery.decided``: those counts since the start of the run.
    """

    name = "delivery"
    keys = ("window",)

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.window = self.positive_option("window", 5.0)
        self.delivered = 0
        self.decided = 0
        self.counted = -1  # the newest link report's tick already in the run's totals

    def update(self, frame: Frame, ctx: Context) -> Values:
        since = frame.time - self.window
        decided = delivered = 0
        newest = self.counted
        for report in reversed(ctx.links):  # newest first: stop at the old and counted
            new, recent = report.tick > self.counted, report.time >= since
            if not (new or recent):
                break
            n, k = int(report.delivered.size), int(np.count_nonzero(report.delivered))
            if new:
                self.decided += n
                self.delivered += k
                newest = max(newest, report.tick)
            if recent:
                decided += n
                delivered += k
        self.counted = newest
        return {"delivery.ratio": delivered / decided if decided else None,
                "delivery.delivered": float(self.delivered),
                "delivery.decided": float(self.decided)}


class Coverage(Metric):
    """How much of the seabed the alive agents watch.

    ``coverage``: the fraction of a ``samples`` = [nx, ny] grid of points over the world's
    horizontal extent (cell centres) within ``radius`` metres (horizontal distance) of an alive
    agent of ``kinds`` (default all): a disc-sensing model of the area the network observes.
    """

    name = "coverage"
    keys = ("radius", "samples", "kinds")

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.radius = float(self.option("radius", 15.0))
        if not self.radius > 0:
            raise ScenarioError(f"{where}.radius", "expected metres > 0")
        samples = config.get("samples", [32, 32])
        if not (isinstance(samples, (list, tuple)) and len(samples) == 2 and all(
                isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in samples)):
            raise ScenarioError(f"{where}.samples", f"expected [nx, ny] integers >= 1, got "
                                f"{samples!r}")
        nx, ny = samples
        (x0, y0), (sx, sy) = setup.origin, setup.size
        xs = x0 + (np.arange(nx) + 0.5) * sx / nx
        ys = y0 + (np.arange(ny) + 0.5) * sy / ny
        gx, gy = np.meshgrid(xs, ys)
        self.points = np.column_stack([gx.ravel(), gy.ravel()])
        kinds = set(chosen_kinds(self, setup))
        self.members = np.array([k in kinds for k in setup.agent_kinds], dtype=bool)

    def update(self, frame: Frame, ctx: Context) -> Values:
        who = frame.alive & self.members[: frame.n]
        xy = frame.pos[who, :2]
        if not xy.shape[0]:
            return {"coverage": 0.0}
        d2 = ((self.points[:, None, :] - xy[None, :, :]) ** 2).sum(axis=-1)
        covered = (d2 <= self.radius * self.radius).any(axis=1)
        return {"coverage": float(np.count_nonzero(covered)) / covered.size}


class Reported(Metric):
    """Numbers the agents report in ``eval``, added up per kind.

    ``reported.<param>.<kind>``: the sum over the alive agents of that kind of their latest
    numeric report of each of ``params`` (None until one reported), e.g. the relay gateway's
    ``received`` readings and the nodes' ``sent`` ones, or the tenders' ``docks``.
    """

    name = "reported"
    keys = ("params", "kinds")

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        params = config.get("params")
        if not (isinstance(params, (list, tuple)) and params
                and all(isinstance(p, str) for p in params)):
            raise ScenarioError(f"{where}.params", f"expected an array of reported parameter "
                                f"names, e.g. [\"received\"], got {params!r}")
        self.params = tuple(params)
        kind_of = np.array(setup.agent_kinds, dtype=object)
        self.members = {k: np.flatnonzero(kind_of == k) for k in chosen_kinds(self, setup)}

    def update(self, frame: Frame, ctx: Context) -> Values:
        values: Values = {}
        for param in self.params:
            column = ctx.param(param)
            for kind, ids in self.members.items():
                value = None
                if column is not None:
                    ids = ids[ids < frame.n]
                    numbers = column.number[ids[frame.alive[ids]]]
                    numbers = numbers[np.isfinite(numbers)]
                    value = float(numbers.sum()) if numbers.size else None
                values[f"reported.{param}.{kind}"] = value
        return values


class BearingSpread(Metric):
    """How evenly the followers surround their leader: the paper's "equidistant spatial spread".

    ``bearing_spread``: the entropy (bits) of the alive followers' horizontal bearings from
    their nearest alive leader in ``sectors`` equal sectors (default 8), and
    ``bearing_spread.normalised``: that divided by ``log2(min(followers, sectors))`` (1: as
    evenly round the leader as their number allows; 0: all on one side). Where
    ``spatial_entropy`` counts the team over the whole world's cells, this looks at the sphere
    round the Explorer that sphere tracing (rule iii) is meant to fill. Undefined without an
    alive leader or with fewer than two alive followers.
    """

    name = "bearing_spread"
    keys = ("leader", "follower", "sectors")

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.leaders = setup.ids_of_kind(self.option("leader", "explorer", str))
        self.followers = setup.ids_of_kind(self.option("follower", "supporter", str))
        self.sectors = self.option("sectors", 8, int)
        if self.sectors < 2:
            raise ScenarioError(f"{where}.sectors", "expected an integer >= 2")
        self._last: tuple[bytes, Values] = (b"", {})

    def update(self, frame: Frame, ctx: Context) -> Values:
        lead = self.leaders[self.leaders < frame.n]
        f = self.followers[self.followers < frame.n]
        counts = kernels.bearing_counts(frame.pos, frame.alive, f, lead, self.sectors)
        key = counts.tobytes()  # the same sectors as last tick: the same values
        if key != self._last[0]:
            k = int(counts.sum())
            if k < 2:
                values: Values = {"bearing_spread": None, "bearing_spread.normalised": None}
            else:
                h = fn.shannon_entropy(counts)
                values = {"bearing_spread": h,
                          "bearing_spread.normalised": h / np.log2(min(k, self.sectors))}
            self._last = (key, values)
        return dict(self._last[1])
