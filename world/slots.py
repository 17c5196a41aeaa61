"""Points kept in fixed-capacity slots, some of them active: the droplets and the slick's nodes.

A state that stores its points this way (a frozen dataclass, renewed every step) needs the same
two things of them: how many are active, and a k-d tree over the active ones that every query
of one state shares. :class:`ActiveSlots` gives both; a subclass names its position and
active-mask fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class ActiveSlots:
    """Base of a frozen state whose points are ``POSITIONS`` rows where ``ACTIVE`` is true.

    ``BALANCED`` is the tree's build: an unbalanced, uncompacted tree takes half the time to
    build and gives the same answers, which pays for a state rebuilt every step (the droplets).
    """

    POSITIONS: ClassVar[str]
    ACTIVE: ClassVar[str]
    BALANCED: ClassVar[bool] = True
    _index: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def count(self) -> int:
        """Number of active slots."""
        return int(np.count_nonzero(getattr(self, self.ACTIVE)))

    def tree(self) -> tuple[cKDTree | None, np.ndarray]:
        """The k-d tree over the active points and their slot indices (built once per state)."""
        if "tree" not in self._index:
            slots = np.flatnonzero(getattr(self, self.ACTIVE))
            tree = None
            if slots.size:
                tree = cKDTree(getattr(self, self.POSITIONS)[slots],
                               balanced_tree=self.BALANCED, compact_nodes=self.BALANCED)
            self._index["tree"] = (tree, slots)
        return self._index["tree"]
