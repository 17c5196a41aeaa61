"""Bulk arrays as little-endian MessagePack ``bin`` fields (``world/state``, ``world/terrain``).

>>> import numpy as np
>>> unpack_array(pack_array(np.arange(3.0), "<f8"), "<f8").tolist()
[0.0, 1.0, 2.0]
"""

from __future__ import annotations

import math

import numpy as np

from shoal.errors import ProtocolError

DTYPES = {"f8": "<f8", "i4": "<i4", "i2": "<i2", "u1": "u1"}
"""The element types the protocol uses, by short name (all little-endian)."""


def pack_array(array: np.ndarray, dtype: str) -> bytes:
    """The bytes of ``array`` as little-endian ``dtype`` in C order: ``pack_array(p, "<f8")``."""
    return np.ascontiguousarray(array, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()


def unpack_array(data: bytes, dtype: str, shape: tuple[int, ...] | None = None,
                 field: str = "bin") -> np.ndarray:
    """A read-only array view of ``data`` as little-endian ``dtype``, reshaped to ``shape``.

    Raises ProtocolError naming ``field`` when the byte count does not fit the dtype or shape.
    """
    dt = np.dtype(dtype).newbyteorder("<")
    if len(data) % dt.itemsize:
        raise ProtocolError(f"{field}: {len(data)} bytes is not a multiple of {dt.itemsize}")
    out = np.frombuffer(data, dtype=dt)
    if shape is not None:
        want = math.prod(int(s) for s in shape if s != -1)  # (np.prod costs µs: hot path)
        if -1 not in shape and out.size != want or (-1 in shape and want and out.size % want):
            raise ProtocolError(f"{field}: {out.size} elements do not fit shape {shape}")
        out = out.reshape(shape)
    return out.astype(dt.newbyteorder("="), copy=False)
