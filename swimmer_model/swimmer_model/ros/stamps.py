"""builtin_interfaces/Time <-> seconds, for nodes that compute with message stamps."""

import math

from builtin_interfaces.msg import Time


def stamp_seconds(stamp: Time) -> float:
    """A stamp as seconds [s]."""
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_stamp(t: float) -> Time:
    """Seconds [s] as a stamp (nanoseconds rounded, never 1e9)."""
    sec = math.floor(t)
    return Time(sec=sec, nanosec=min(round((t - sec) * 1e9), 999_999_999))
