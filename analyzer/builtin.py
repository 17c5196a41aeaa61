"""The built-in metrics (docs/analyzer.md has the formulas and the ``[metrics.*]`` keys).

``alive``, ``state_entropy``, ``spatial_entropy``, ``range_ratio``, ``connectivity`` and
``cycle`` (``powered``, ``delivery``, ``coverage``, ``reported`` and ``bearing_spread`` are in
:mod:`.builtin_service`; :data:`shoal.analyzer.metrics.BUILTIN` names them all). Each is a thin
class over :mod:`.functions`; per tick they do a few numpy calls over all agents at once.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from shoal.analyzer import functions as fn
from shoal.analyzer import kernels
from shoal.analyzer.context import Context, ParamColumn, Setup
from shoal.analyzer.frame import Frame
from shoal.analyzer.metrics import Metric, Values
from shoal.errors import ScenarioError


class AliveCount(Metric):
    """How many agents are alive.

    ``alive`` (bodies alive in world/state), ``alive.<kind>``, ``alive.tokens`` (live
    ``alive/<id>`` liveliness tokens; None until the subscription has reported).
    """

    name = "alive"
    keys = ()

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.kind_names = sorted(set(setup.agent_kinds))

    def update(self, frame: Frame, ctx: Context) -> Values:
        alive = frame.alive
        values: Values = {"alive": float(np.count_nonzero(alive))}
        counts = np.bincount(frame.kind[alive].astype(np.int64), minlength=len(frame.kinds))
        for name in self.kind_names:
            k = frame.kinds.index(name) if name in frame.kinds else -1
            values[f"alive.{name}"] = float(counts[k]) if k >= 0 else 0.0
        values["alive.tokens"] = float(len(ctx.tokens)) if ctx.tokens_seen else None
        return values


class StateEntropy(Metric):
    """Diversity of the agents' reported states (evaluation mode).

    ``entropy.<param>``: Shannon entropy (bits) over the alive agents of each reported
    ``eval/<id>`` parameter. Strings, booleans and integers count as discrete states; floats are
    binned by ``bins.<param>`` (a width, or ``{width, origin}`` or ``{edges = [...]}``), else by
    ``default_width``. Reports older than ``max_age`` simulated seconds are ignored.
    """

    name = "state_entropy"
    prefix = "entropy"
    keys = ("params", "kinds", "default_width", "max_age", "bins")

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        params = config.get("params")
        if params is not None and not (
                isinstance(params, (list, tuple)) and all(isinstance(p, str) for p in params)):
            raise ScenarioError(f"{where}.params", f"expected an array of names, got {params!r}")
        self.params: tuple[str, ...] | None = tuple(params) if params is not None else None
        self.default_width = float(self.option("default_width", 1.0))
        self.max_age = float(self.option("max_age", 1.0))
        if not self.default_width > 0:
            raise ScenarioError(f"{where}.default_width", "expected a number > 0")
        bins = config.get("bins", {})
        if not isinstance(bins, Mapping):
            raise ScenarioError(f"{where}.bins", f"expected a table, got {bins!r}")
        self.bins: dict[str, dict[str, Any]] = {}
        for key, spec in bins.items():
            self.bins[key] = _bin_spec(spec, f"{where}.bins.{key}")
        self.seen: list[str] = list(self.params or ())
        kinds = config.get("kinds")
        if kinds is not None and not (
                isinstance(kinds, (list, tuple)) and all(isinstance(k, str) for k in kinds)):
            raise ScenarioError(f"{where}.kinds", f"expected an array of kind names, got {kinds!r}")
        self.members = np.array([kinds is None or k in kinds for k in setup.agent_kinds], bool)
        self._last: dict[str, tuple[tuple[int, bytes], float]] = {}

    def update(self, frame: Frame, ctx: Context) -> Values:
        for key in ctx.params:
            if key not in self.seen and (self.params is None or key in self.params):
                self.seen.append(key)
        values: Values = {}
        n = frame.n
        for key in self.seen:
            column = ctx.param(key)
            h = None
            if column is not None:
                mask = frame.alive & (column.time[:n] >= frame.time - self.max_age)
                mask[: self.members.size] &= self.members[:n]
                if mask.any():
                    h = self._cached(key, column, mask)
            values[f"entropy.{key}"] = h
        return values

    def _cached(self, key: str, column: ParamColumn, mask: np.ndarray) -> float:
        """The entropy, recomputed only when a report came in or the set of agents changed.

        Reports arrive every ``eval_interval`` (ten ticks by default), so most ticks reuse it.
        """
        stamp = (column.version, mask.tobytes())
        hit = self._last.get(key)
        if hit is not None and hit[0] == stamp:
            return hit[1]
        h = self._entropy(key, column, mask)
        self._last[key] = (stamp, h)
        return h

    def _entropy(self, key: str, column: ParamColumn, mask: np.ndarray) -> float:
        floats = column.is_float[: mask.size][mask]
        if floats.all():
            spec = self.bins.get(key, {"width": self.default_width})
            return fn.label_entropy(fn.bin_values(column.number[: mask.size][mask], **spec))
        labels = column.label[: mask.size][mask]
        if floats.any():  # a parameter reported as float by some, as a label by others
            labels = np.array([str(x) for x in column.number[: mask.size][mask][floats]]
                              + list(labels[~floats]), dtype=object)
        return fn.label_entropy(labels.astype(str))


def _bin_spec(spec: Any, where: str) -> dict[str, Any]:
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        if spec <= 0:
            raise ScenarioError(where, f"expected a bin width > 0, got {spec!r}")
        return {"width": float(spec)}
    if isinstance(spec, Mapping):
        if "edges" in spec:
            edges = spec["edges"]
            ok = isinstance(edges, (list, tuple)) and len(edges) > 0 and all(
                isinstance(e, (int, float)) and not isinstance(e, bool) for e in edges)
            if not ok or list(edges) != sorted(edges):
                raise ScenarioError(f"{where}.edges", "expected an ascending array of numbers")
            return {"edges": [float(e) for e in edges]}
        width = spec.get("width")
        if not isinstance(width, (int, float)) or isinstance(width, bool) or width <= 0:
            raise ScenarioError(f"{where}.width", f"expected a number > 0, got {width!r}")
        origin = spec.get("origin", 0.0)
        return {"width": float(width), "origin": float(origin)}
    raise ScenarioError(where, f"expected a bin width or a table, got {spec!r}")


class SpatialEntropy(Metric):
    """How evenly the alive agents spread over the world.

    ``spatial_entropy``: entropy (bits) of the alive agents' occupancy of a grid of ``cells``
    (``[nx, ny]`` horizontal, or ``[nx, ny, nz]`` with depth) over the world's extent, and
    ``spatial_entropy.normalised``: that divided by ``log2(min(alive, cells))``.
    """

    name = "spatial_entropy"
    keys = ("cells",)

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        cells = config.get("cells", [8, 8])
        if not (isinstance(cells, (list, tuple)) and len(cells) in (2, 3) and all(
                isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in cells)):
            raise ScenarioError(f"{where}.cells", f"expected [nx, ny] or [nx, ny, nz] of "
                                f"integers >= 1, got {cells!r}")
        self.cells = tuple(int(c) for c in cells)
        self.origin = np.array([*setup.origin, -setup.depth])
        self.size = np.array([*setup.size, setup.depth])
        self.total = int(np.prod(self.cells))
        self._cells = np.array(self.cells, dtype=np.int64)
        self._last: tuple[bytes, float] = (b"", 0.0)  # occupancy counts -> their entropy

    def update(self, frame: Frame, ctx: Context) -> Values:
        # kernels.grid_counts is fn.grid_counts of the alive agents in one compiled pass
        counts = kernels.grid_counts(frame.pos, self.origin, self.size, self._cells, frame.alive)
        key = counts.tobytes()  # the team changes cells far less often than every tick
        if key != self._last[0]:
            self._last = (key, fn.shannon_entropy(counts))
        h = self._last[1]
        k = min(int(np.count_nonzero(frame.alive)), self.total)
        return {"spatial_entropy": h,
                "spatial_entropy.normalised": h / np.log2(k) if k > 1 else None}


class RangeRatio(Metric):
    """The paper's Figure 3 measure: actual / specified range of the Supporters.

    Per follower ``range_ratio.<id>`` = distance to its nearest
    alive leader / its specified range (``params.<range_param>``; an ``eval`` report of that
    parameter overrides it); ``range_ratio.mean`` over alive followers, ``range_ratio.closest``
    of the follower nearest a leader; ``range_ratio.mean_after`` and ``.closest_after``: their
    averages over the ticks from simulated time ``after`` on (None before).
    """

    name = "range_ratio"
    keys = ("leader", "follower", "range_param", "after", "per_agent")

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.leader = self.option("leader", "explorer", str)
        self.follower = self.option("follower", "supporter", str)
        self.range_param = self.option("range_param", "range", str)
        self.after = float(self.option("after", 10.0))
        self.followers = setup.ids_of_kind(self.follower)
        self.leaders = setup.ids_of_kind(self.leader)
        specified = []
        for i in self.followers:
            r = setup.agent_params[i].get(self.range_param, np.nan)
            specified.append(float(r) if isinstance(r, (int, float)) and r > 0 else np.nan)
        self.specified = np.array(specified, dtype=np.float64)
        self.per_agent = bool(self.option("per_agent", self.followers.size <= 100, bool))
        self.names = [f"range_ratio.{i}" for i in self.followers.tolist()]
        self.sums = np.zeros(2)
        self.count = np.zeros(2, dtype=np.int64)

    def update(self, frame: Frame, ctx: Context) -> Values:
        values: Values = {}
        f, lead = self.followers, self.leaders
        if f.size and f[-1] >= frame.n or lead.size and lead[-1] >= frame.n:
            f, lead = f[f < frame.n], lead[lead < frame.n]
        specified = self.specified[: f.size]
        reported = ctx.param(self.range_param)
        if reported is not None:
            specified = specified.copy()
            r = reported.number[f]
            ok = np.isfinite(r) & (r > 0)
            specified[ok] = r[ok]
        # fn.nearest + fn.range_ratios over the alive followers and leaders, in one pass
        ratios, dist = kernels.nearest_ratios(frame.pos, frame.alive, f, lead, specified)
        if self.per_agent:
            for name, r in zip(self.names, ratios.tolist(), strict=False):  # f: a prefix
                values[name] = None if r != r else r
        mean = closest = None
        if np.isfinite(ratios).any():
            valid = ratios == ratios  # np.nanmean's own sum and count, without its overhead
            mean = float(np.where(valid, ratios, 0.0).sum() / np.count_nonzero(valid))
            closest = float(ratios[int(np.argmin(dist))])
            if frame.time >= self.after:
                self.sums += (mean, closest)
                self.count += 1
        values["range_ratio.mean"] = mean
        values["range_ratio.closest"] = closest
        n = self.count[0]
        values["range_ratio.mean_after"] = float(self.sums[0] / n) if n else None
        values["range_ratio.closest_after"] = float(self.sums[1] / n) if n else None
        return values


class Connectivity(Metric):
    """Who heard whom recently, as graph components.

    ``connectivity.components`` and ``connectivity.largest_fraction`` of the undirected graph
    of alive agents with an edge where one heard the other (a delivered link in ``router/links``)
    within the last ``window`` simulated seconds; ``connectivity.edges`` distinct pairs.
    """

    name = "connectivity"
    keys = ("window",)

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.window = self.positive_option("window", 5.0)

    def update(self, frame: Frame, ctx: Context) -> Values:
        src, dst = ctx.links_since(frame.time - self.window)
        if src.size:
            count, largest = fn.connectivity(frame.n, src, dst, frame.alive)
        else:  # no edges: every alive agent is its own component (fn.connectivity's answer)
            count = int(np.count_nonzero(frame.alive))
            largest = 1.0 / count if count else 0.0
        pairs = 0
        if src.size:
            a, b = np.minimum(src, dst).astype(np.int64), np.maximum(src, dst).astype(np.int64)
            ok = (a != b) & (b < frame.n) & (a >= 0)
            pairs = int(np.unique(a[ok] * frame.n + b[ok]).size)
        return {"connectivity.components": float(count),
                "connectivity.largest_fraction": largest if count else None,
                "connectivity.edges": float(pairs)}


class CycleHealth(Metric):
    """Is the world keeping its cycle.

    ``cycle.ticks_per_s``: world ticks per wall second seen over the last ``window`` wall
    seconds; ``cycle.nominal_ticks_per_s`` = 1 / cycle; ``cycle.rate_ratio`` their ratio;
    ``cycle.realtime_factor`` simulated seconds per wall second; ``cycle.deadline_misses``,
    ``cycle.lockstep_timeouts`` from world/events; ``cycle.missed_ticks`` ticks never seen.
    """

    name = "cycle"
    keys = ("window",)

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        self.window = self.positive_option("window", 1.0)
        self.nominal = 1.0 / setup.cycle if setup.cycle > 0 else None
        self.history: deque[tuple[float, int, float]] = deque()
        self.last_tick: int | None = None
        self.missed = 0

    def update(self, frame: Frame, ctx: Context) -> Values:
        h = self.history
        h.append((frame.wall, frame.tick, frame.time))
        while len(h) > 2 and h[0][0] < frame.wall - self.window:
            h.popleft()
        if self.last_tick is not None and frame.tick > self.last_tick + 1:
            self.missed += frame.tick - self.last_tick - 1
        self.last_tick = frame.tick
        rate = factor = None
        span = h[-1][0] - h[0][0]
        if len(h) >= 2 and span > 0:
            rate = (h[-1][1] - h[0][1]) / span
            factor = (h[-1][2] - h[0][2]) / span
        return {
            "cycle.ticks_per_s": rate,
            "cycle.nominal_ticks_per_s": self.nominal,
            "cycle.rate_ratio": rate / self.nominal if rate is not None and self.nominal else None,
            "cycle.realtime_factor": factor,
            "cycle.deadline_misses": float(ctx.deadline_misses),
            "cycle.lockstep_timeouts": float(ctx.lockstep_timeouts),
            "cycle.missed_ticks": float(self.missed),
        }
