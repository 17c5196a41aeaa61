"""Channel media as plugins: each medium is one module exporting one :class:`Medium`.

A medium turns a batch of transmissions into receptions and decides them. The router's core
(:mod:`shoal.router.core`) knows no medium by name: it asks each medium of the scenario's
``[channel]`` model to ``parse`` its table, then per batch to ``evaluate`` the receptions and,
when their last bit has arrived, to ``decide`` them (after the medium-independent modem
queues, half-duplex and interference of :mod:`shoal.router.schedule`), and to ``corrupt`` the
payload of a frame it delivered with errors.

:data:`REGISTRY` names the built-in media as ``"module:attr"`` entries (as metrics and
behaviours are named), imported only when a scenario uses them. A scenario replaces a medium's
model with ``[channel.<medium>] use = "module:attr"`` (docs/router.md, "Adding a medium").
A medium's name is what agents put in ``tx.medium`` (SPEC §4.11); the wire carries the names of
:data:`shoal.protocol.schema.MEDIA`, so a model is registered under one of them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shoal.errors import ScenarioError
from shoal.plugins import load_attr
from shoal.protocol.schema import MEDIA as WIRE_MEDIA
from shoal.router.sightlines import SightCache

REGISTRY: dict[str, str] = {
    "acoustic": "shoal.router.media.acoustic:MEDIUM",
    "optical": "shoal.router.media.optical:MEDIUM",
}
"""Built-in media by the name agents put in ``tx.medium``."""

MODEM_FIELDS = ("bit_rate", "overhead_bits", "max_frame_bytes", "half_duplex", "interference")
"""What every medium's parsed configuration carries (the core's modem queues need them)."""


@dataclass(frozen=True)
class Surroundings:
    """What a medium's evaluation may use besides the positions: terrain, water, keyed draws."""

    los: Any  # shoal.router.los.LineOfSight over the world's heightfield
    sound: Any  # shoal.router.sound.SoundSpeed (the water column's travel times)
    seed_word: np.uint64  # shoal.router.keyed.seed_word(seed)
    seed: int
    sight: SightCache = field(default_factory=SightCache)  # LOS kept while agents keep still


def _keep(cfg: Any, data: bytes, snr_db: float, seed: int, src: int, dst: int,
          frame: int) -> bytes:
    return data


@dataclass(frozen=True)
class Medium:
    """One medium's channel model: four functions over its own configuration ``cfg``.

    - ``parse(table, where) -> cfg``: the medium's ``[channel.<medium>]`` table (without
      ``use``); ``cfg`` carries :data:`MODEM_FIELDS`; bad values raise ScenarioError naming
      ``where.key``;
    - ``evaluate(cfg, around, batch) -> links.Receptions``: the receptions of the batch's
      candidates (a :class:`~shoal.router.links.Candidates`: every transmission and every other
      alive agent, with distances and draw keys), with ``around`` a :class:`Surroundings`;
    - ``decide(cfg, rec, interference) -> (outcome codes, snr_db)``: ``interference`` is the
      overlapping receptions' power relative to the noise (zeros when ``cfg.interference`` is
      false); outcome codes are :data:`shoal.router.links.OUTCOMES` indices;
    - ``corrupt(cfg, data, snr_db, seed, src, dst, frame) -> bytes``: the payload of a reception
      decided ``corrupted`` (default: unchanged; only a medium that decides ``corrupted`` needs it).
    """

    parse: Callable[[Mapping[str, Any], str], Any]
    evaluate: Callable[..., Any]
    decide: Callable[..., tuple[Any, Any]]
    corrupt: Callable[..., bytes] = _keep


def resolve(name: str, spec: str | None, *, where: str) -> Medium:
    """The :class:`Medium` for ``name``: ``spec`` (``"module:attr"``) or the registry's entry."""
    if name not in WIRE_MEDIA:
        raise ScenarioError(where, f"unknown medium {name!r}: agents name a medium in tx.medium, "
                            f"which carries {' or '.join(WIRE_MEDIA)} (SPEC §4.11)")
    spec = spec if spec is not None else REGISTRY.get(name)
    if spec is None:
        raise ScenarioError(where, f"no model registered for medium {name!r}; name one with "
                            f"[channel.{name}] use = \"module:attr\"")
    medium = load_attr(spec, where=where, what="a Medium")
    if not isinstance(medium, Medium):
        raise ScenarioError(where, f"{spec!r} is not a shoal.router.media.Medium")
    return medium


def parse(medium: Medium, table: Mapping[str, Any], *, where: str) -> Any:
    """``medium.parse(table)``, checked to carry the modem constants the core needs."""
    cfg = medium.parse(table, where)
    missing = [f for f in MODEM_FIELDS if not hasattr(cfg, f)]
    if missing:
        raise ScenarioError(where, f"the medium's configuration lacks {', '.join(missing)}")
    return cfg
