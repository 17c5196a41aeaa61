"""The numpy arithmetic of the water model's compiled table look-up (the tests' reference)."""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.world.water import WaterModel


def lookup_numpy(self: WaterModel, name: str, z: Any) -> np.ndarray:
    """:meth:`_lookup` in plain numpy (the reference the compiled pass is tested against)."""
    depth = np.maximum(-np.asarray(z, dtype=np.float64), 0.0)
    values = self._table[name]
    f = depth * (1.0 / self.table_step)
    i = np.minimum(f.astype(np.intp), values.shape[0] - 2)
    low = values[i]
    out = low + (values[i + 1] - low) * (f - i)
    deep = depth > self._table["depth"][-1]
    if np.any(deep):
        out[deep] = self.column(depth[deep])[name]
    return out
