"""The servo driver's diagnostics: its values (state, counters, frame rate) and its health
(a level and one line). Pure: the node maps the level to a DiagnosticStatus level."""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass

from swimmer_driver.servo.core import ServoDriverCore
from swimmer_driver.servo.frame_pump import FramePump
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_driver.servo.source_gate import SourceGate


class Level(enum.IntEnum):
    """Health levels, numbered as diagnostic_msgs numbers them."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass
class RequestCounters:
    """What the node refused before the core saw it."""

    dropped_names: int = 0  # setpoints naming other joints
    refused_arm: int = 0  # arm requests from outside the session
    refused_bind: int = 0  # bind requests from outside the session


def health(
    *,
    connected: bool,
    last_error: str | None,
    foreign: set[str],
    armed: bool,
    setpoint_age: float,
    watchdog_timeout: float,
) -> tuple[Level, str]:
    """Level and one-line message for the driver's state."""
    if not connected:
        return Level.ERROR, f'port down: {last_error}'
    if foreign:
        return Level.WARN, f'refusing setpoints from {", ".join(sorted(foreign))}'
    if not armed:
        return Level.OK, 'disarmed: neutral'
    if setpoint_age > watchdog_timeout:
        return Level.WARN, 'armed, no fresh setpoints: neutral'
    return Level.OK, 'armed, following setpoints'


class DriverStatus:
    """The diagnostics of one driver: `values()` (the frame rate since the previous call),
    `health()`, and `trip_warning()`: a line per watchdog trip."""

    def __init__(
        self,
        core: ServoDriverCore,
        link: SerialLink,
        pump: FramePump,
        gate: SourceGate,
        watchdog_timeout: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.core, self.link, self.pump, self.gate = core, link, pump, gate
        self.watchdog_timeout = watchdog_timeout
        self.requests = RequestCounters()
        self._clock = clock
        self._rate_sample = (clock(), 0)
        self._reported_trips = 0

    def values(self) -> dict[str, bool | int | float]:
        """State, counters and the frame rate [Hz] since the previous call."""
        now, written = self._clock(), self.link.counters.frames_written
        then, written_then = self._rate_sample
        self._rate_sample = (now, written)
        counters = self.core.counters.as_dict()
        counters['drops_joint_names'] = self.requests.dropped_names
        counters['drops'] += self.requests.dropped_names
        counters['refused_arm_requests'] = self.requests.refused_arm
        counters['refused_bind_requests'] = self.requests.refused_bind
        counters['foreign_publishers'] = len(self.gate.foreign)
        link = self.link.counters
        return {
            'armed': self.core.armed,
            'connected': self.link.connected,
            'frame_rate': round((written - written_then) / (now - then), 2),
            **counters,
            'frames_written': written,
            'port_losses': link.write_errors,
            'open_failures': link.open_failures,
            'reconnects': link.reconnects,
            'missed_deadlines': self.pump.missed,
            'setpoint_age': round(self.core.setpoint_age(), 3),
        }

    def health(self) -> tuple[Level, str]:
        return health(
            connected=self.link.connected,
            last_error=self.link.last_error,
            foreign=self.gate.foreign,
            armed=self.core.armed,
            setpoint_age=self.core.setpoint_age(),
            watchdog_timeout=self.watchdog_timeout,
        )

    def trip_warning(self) -> str | None:
        """A line when the watchdog tripped since the previous call, else None."""
        trips = self.core.counters.watchdog_trips
        tripped, self._reported_trips = trips > self._reported_trips, trips
        if not tripped:
            return None
        return f'setpoint watchdog: no setpoint for {self.watchdog_timeout} s, returning to neutral'
