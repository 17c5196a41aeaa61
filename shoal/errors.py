"""Errors that users see: each one says what was wrong and where."""

from __future__ import annotations


class ShoalError(Exception):
    """Base class for every error shoal reports to a user."""


class ScenarioError(ShoalError):
    """A scenario file (or a table in it) is invalid.

    ``where`` names the file and the key path, e.g. ``scenarios/x.toml: agents[1].count``.
    """

    def __init__(self, where: str, problem: str) -> None:
        self.where = where
        self.problem = problem
        super().__init__(f"{where}: {problem}")


class TerrainError(ShoalError):
    """A height map or terrain array cannot be used; the message names the file and the problem."""


class ProtocolError(ShoalError):
    """A message on the bus does not follow ``protocol/SPEC.md``; the message says why."""
