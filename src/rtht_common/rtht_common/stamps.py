"""Header stamps of loop samples: test start plus ``step / rate``, in integer nanoseconds."""

from __future__ import annotations

import struct
from typing import Any

_STAMP = struct.Struct('<iI')


def stamp_ns(epoch_ns: int, step: int, rate: float) -> int:
    """Header time of ``step``: test start plus ``step / rate`` (integer ns)."""
    return epoch_ns + round(step * 1e9 / rate)


def to_time_msg(nanoseconds: int) -> Any:
    """``builtin_interfaces/Time`` of an integer ns count."""
    from builtin_interfaces.msg import Time

    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def from_time_msg(stamp: Any) -> int:
    """Integer ns of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def serialized_stamp_ns(raw: bytes) -> int:
    """Header stamp (ns) of a serialized loop message, without deserialising it: the stamp follows
    the 4-byte CDR encapsulation (every message of ours starts with a ``std_msgs/Header``)."""
    sec, nanosec = _STAMP.unpack_from(raw, 4)
    return sec * 1_000_000_000 + nanosec
