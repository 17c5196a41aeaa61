"""The shoal wire protocol: key expressions, message codec and test vectors.

``protocol/SPEC.md`` (shipped with this package) is the contract for every language. This package
is the Python side of it::

    from shoal.protocol import encode, decode, keys
    data = encode("act", {"id": 3, "tick": 10, "thrust": [1.0, 0.0, 0.0]})
    decode("act", data)      # {'v': 1, 'id': 3, 'tick': 10, 'thrust': [1.0, 0.0, 0.0]}
    keys.act("demo", 3)      # 'shoal/demo/act/3'

Every decode error is a :class:`~shoal.errors.ProtocolError` whose message names the field.
"""

from shoal.errors import ProtocolError
from shoal.protocol import keys
from shoal.protocol.arrays import pack_array, unpack_array
from shoal.protocol.codec import (
    check_state,
    decode,
    decode_act,
    decode_sense,
    encode,
    encode_clock,
    encode_metrics,
    encode_state,
    to_bytes,
    validate,
)
from shoal.protocol.qos import ENCODING, per_tick_publisher_options
from shoal.protocol.schema import KINDS, SPECS, VERSION

__all__ = [
    "ENCODING",
    "KINDS",
    "SPECS",
    "VERSION",
    "ProtocolError",
    "check_state",
    "decode",
    "decode_act",
    "decode_sense",
    "encode",
    "encode_clock",
    "encode_metrics",
    "encode_state",
    "keys",
    "pack_array",
    "per_tick_publisher_options",
    "to_bytes",
    "unpack_array",
    "validate",
]
