"""builtin_interfaces/Time <-> integer nanoseconds and float seconds, in one place.

Works on any object with `sec` and `nanosec`; the other direction builds the message class
given (default builtin_interfaces Time). No rclpy.
"""

from typing import Any, Protocol, TypeVar

from builtin_interfaces.msg import Time

from swimmer_model.units import NS_PER_S


class StampLike(Protocol):
    sec: int
    nanosec: int


T = TypeVar('T')


def stamp_ns(stamp: StampLike) -> int:
    """A Time message as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def stamp_seconds(stamp: StampLike) -> float:
    """A Time message as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def ns_stamp(ns: int, time_type: type[T] | Any = Time) -> T:
    """Integer nanoseconds as a message of `time_type` (builtin_interfaces.msg.Time)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return time_type(sec=sec, nanosec=nanosec)


def seconds_stamp(t: float, time_type: type[T] | Any = Time) -> T:
    """Float seconds as a message of `time_type`, rounded to the nanosecond."""
    return ns_stamp(round(t * NS_PER_S), time_type)
