"""Exact keys declared where a session receives through a wildcard, so that Zenoh caches routes.

The world takes every ``act/<id>`` through one ``act/*`` subscription, an agent host every
``sense/<id>``, ``error/<id>`` and ``rx/<id>`` through one wildcard each (a subscription per key
costs every sample a match). Declaring the exact keys beside them costs nothing on the wire and
keeps each sample's route cached (docs/runtime.md, Performance).
"""

from __future__ import annotations

from collections.abc import Iterable

import zenoh


class DeclaredKeys:
    """Exact keys declared in one session (:func:`declare_keys`); ``undeclare()`` drops them."""

    def __init__(self, session: zenoh.Session, key_names: Iterable[str]) -> None:
        self._session = session
        self.keys = [session.declare_keyexpr(name) for name in key_names]

    def undeclare(self) -> None:
        """Best effort on the way out, as :func:`shoal.bus.net.undeclare_all`."""
        keys, self.keys = self.keys, []
        for key in keys:
            try:
                self._session.undeclare(key)
            except Exception:  # noqa: BLE001, S110 - already gone with the session
                pass


def declare_keys(session: zenoh.Session, key_names: Iterable[str]) -> DeclaredKeys:
    """Declare exact keys this session receives on through a wildcard subscription.

    Zenoh (1.10) caches a sample's route on the routing-table resource of the sample's own key;
    a key seen only through a wildcard (``sense/*``, ``act/*``) has no such resource, so every
    sample's route was computed afresh by a walk over the session's table, O(N) per sample with
    N agents' keys in it (docs/runtime.md, Performance). A declaration creates the resource and
    stays inside the session: nothing changes on the wire. The result undeclares like any
    other entity (:func:`shoal.bus.net.undeclare_all`).
    """
    return DeclaredKeys(session, key_names)
