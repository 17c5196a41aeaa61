"""The scenario's ``[channel]`` table: which channel model the router applies, and its constants.

```toml
[channel]
model = "acoustic+optical"        # "ideal", or media joined by "+": "acoustic", "optical", ...
los_step_m = 1.0                  # line-of-sight sampling step (m)
los_engine = "terrain"            # or "router": the router's own (faster) LOS kernel
[channel.acoustic]
frequency_khz = 25.0  source_level_db = 170.0  bandwidth_hz = 5000.0  bit_rate = 1000.0
sound_speed = "column"            # the [water] column's profile (default), or a fixed m/s
[channel.optical]
water_type = "coastal"            # or attenuation_per_m = 0.3
```

Each medium's table is parsed by that medium (:mod:`shoal.router.media`): the registry's, or
the one its ``use = "module:attr"`` names. For a single-medium model the medium's keys may also
sit directly in ``[channel]``. Without ``model`` the model follows the sub-tables present
(none: ``ideal``). Every key, its unit and its default is listed in docs/router.md; unknown
media, unknown keys and bad values raise :class:`shoal.errors.ScenarioError` naming
``where.key``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from shoal.errors import ScenarioError
from shoal.router import media as registry
from shoal.router.media import Medium
from shoal.router.media import check as ck

IDEAL = "ideal"
_SHARED = ("los_step_m", "los_engine", "settle_ticks")


@dataclass(frozen=True)
class ChannelConfig:
    """The router's whole channel configuration.

    ``configs`` holds each medium's parsed table and ``models`` its :class:`Medium`, by the name
    agents put in ``tx.medium``; the ideal channel has neither.
    """

    model: str = IDEAL
    configs: Mapping[str, Any] = field(default_factory=dict)
    models: Mapping[str, Medium] = field(default_factory=dict)
    los_step_m: float = 1.0
    max_frame_bytes: int = 65536  # the ideal channel's limit
    los_engine: str = "terrain"  # "terrain" (the world's kernel) or "router" (see los.py)
    settle_ticks: int = 1  # ticks past a reception's last bit before it is decided (core.py)

    @property
    def media(self) -> tuple[str, ...]:
        """The media this model carries (the ideal channel carries every wire medium)."""
        return registry.WIRE_MEDIA if self.model == IDEAL else tuple(self.configs)

    @property
    def acoustic(self) -> Any:
        """The acoustic medium's configuration, or None when the model has no acoustic medium."""
        return self.configs.get("acoustic")

    @property
    def optical(self) -> Any:
        """The optical medium's configuration, or None when the model has no optical medium."""
        return self.configs.get("optical")

    def frame_limit_bytes(self, medium: str) -> int:
        """Largest payload accepted on ``medium``."""
        if self.model == IDEAL:
            return self.max_frame_bytes
        return int(self.configs[medium].max_frame_bytes)

    @classmethod
    def from_config(cls, table: Mapping[str, Any] | None, *, where: str) -> ChannelConfig:
        """Parse a scenario's ``[channel]`` table (``None`` or ``{}`` is the ideal channel)."""
        table = dict(table or {})
        if not isinstance(table, dict):
            raise ScenarioError(where, "expected a table")
        model = table.pop("model", None)
        subs = {k: table.pop(k) for k in list(table) if isinstance(table[k], Mapping)}
        if model is None:
            for medium in subs:
                if medium not in registry.WIRE_MEDIA:
                    raise ScenarioError(f"{where}.{medium}", _unknown(medium))
            order = [m for m in registry.REGISTRY if m in subs] + \
                    [m for m in subs if m not in registry.REGISTRY]
            model = "+".join(order) or IDEAL
        if not isinstance(model, str):
            raise ScenarioError(f"{where}.model", f"expected a string, got {model!r}")
        # max_frame_bytes in [channel] itself is the ideal channel's; otherwise a medium's key
        shared = _SHARED + (("max_frame_bytes",) if model == IDEAL else ())
        common = {k: table.pop(k) for k in shared if k in table}
        media = _media(model, where)
        for medium in subs:
            if medium not in media:
                raise ScenarioError(f"{where}.{medium}", f"model {model!r} does not use {medium}")
        if table:  # flat medium keys in [channel] itself
            if len(media) != 1:
                raise ScenarioError(
                    f"{where}.{sorted(table)[0]}",
                    f"unknown key for model {model!r} (medium keys go in [channel.<medium>], "
                    f"here {' and '.join(f'[channel.{m}]' for m in media) or 'none'})",
                )
            subs[media[0]] = {**table, **dict(subs.get(media[0], {}))}
        los_step = ck.number(common, "los_step_m", 1.0, where, low=1e-3)
        engine = common.get("los_engine", "terrain")
        if engine not in ("terrain", "router"):
            raise ScenarioError(f"{where}.los_engine", f"expected 'terrain' or 'router', "
                                                       f"got {engine!r}")
        max_bytes = ck.integer(common, "max_frame_bytes", 65536, where, low=1)
        settle = ck.integer(common, "settle_ticks", 1, where, low=0)
        configs, models = {}, {}
        for medium in media:
            sub = dict(subs.get(medium, {}))
            spec = sub.pop("use", None)
            if spec is not None and not isinstance(spec, str):
                raise ScenarioError(f"{where}.{medium}.use",
                                    f"expected \"module:attr\", got {spec!r}")
            models[medium] = registry.resolve(medium, spec, where=f"{where}.{medium}" + (
                ".use" if spec is not None else ""))
            configs[medium] = registry.parse(models[medium], sub, where=f"{where}.{medium}")
        return cls(model, configs, models, los_step, max_bytes, engine, settle)


def _media(model: str, where: str) -> tuple[str, ...]:
    """The media of ``model`` ("ideal": none); an unknown or repeated medium is an error."""
    if model == IDEAL:
        return ()
    media = tuple(model.split("+"))
    for medium in media:
        if medium not in registry.WIRE_MEDIA:
            raise ScenarioError(f"{where}.model", f"{_unknown(medium)} in {model!r}; expected "
                                f"{IDEAL!r} or media joined by '+'")
    if len(set(media)) != len(media):
        raise ScenarioError(f"{where}.model", f"a medium is named twice in {model!r}")
    return media


def _unknown(medium: str) -> str:
    return (f"unknown medium {medium!r} (the media agents can name in tx.medium are "
            f"{', '.join(registry.WIRE_MEDIA)})")
