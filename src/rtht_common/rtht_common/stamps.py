"""Header stamps of loop samples: test start plus ``step / rate``, in integer nanoseconds."""

from __future__ import annotations

from typing import Any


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
