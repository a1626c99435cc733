"""Servo driver core: setpoints in, the channel values of the next MULTI frame out.

A plain class with an injected clock, driven by the servo_driver node (or a test):

- `submit(positions, stamp)` takes joint setpoints [rad]. Non-finite or wrong-length
  setpoints are dropped, setpoints older than the watchdog timeout or older than the last
  accepted one are dropped, out-of-range angles are clamped; all of it is counted.
- `next_frame(now)` moves the commanded angles toward the target at each joint's max rate
  and returns the frame's channels. The target is the last setpoint while armed and the
  setpoint watchdog is fresh, otherwise the neutral pose (0 rad). The driver starts
  disarmed, at neutral; arming starts from wherever the commanded angles are, so motion
  after arming, after a watchdog trip or after disarming is always rate-limited. A watchdog
  trip (the setpoint stream stopped) is counted whether armed or not.

Setpoint stamps and frame times are seconds on the core's clock.
"""

from __future__ import annotations

import enum
import math
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from swimmer_driver.servo.calibration import Calibration
from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.servo.watchdog import SetpointWatchdog

DEFAULT_WATCHDOG_TIMEOUT = 0.2
"""Seconds without a setpoint before the driver returns to neutral."""
MAX_STEP_PERIODS = 2.0
"""A frame after a stall moves at most this many frame periods' worth of rate limit, so a
late frame never becomes one big step."""


class DropReason(enum.StrEnum):
    """Why a setpoint was not used."""

    NON_FINITE = 'non_finite'
    WRONG_LENGTH = 'wrong_length'
    STALE = 'stale'
    OUT_OF_ORDER = 'out_of_order'


@dataclass
class DriverCounters:
    """Diagnostics counters, monotonic over the driver's life."""

    frames: int = 0
    write_errors: int = 0
    setpoints: int = 0
    clamps: int = 0
    watchdog_trips: int = 0
    drops: Counter[DropReason] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, int]:
        """Flat name -> count mapping, e.g. for diagnostic_msgs key/values."""
        flat = {
            'frames': self.frames,
            'write_errors': self.write_errors,
            'setpoints': self.setpoints,
            'clamps': self.clamps,
            'watchdog_trips': self.watchdog_trips,
            'drops': sum(self.drops.values()),
        }
        flat.update({f'drops_{reason.value}': self.drops[reason] for reason in DropReason})
        return flat


class SubmitResult(NamedTuple):
    """Outcome of one `submit`: accepted or the drop reason, and how many joints were clamped."""

    accepted: bool
    clamped: int
    reason: DropReason | None


class FrameCommand(NamedTuple):
    """What to send next: 16 channel values, the commanded joint angles [rad], armed state."""

    channels: tuple[int, ...]
    commanded_angles: tuple[float, ...]
    armed: bool


class ServoDriverCore:
    """Calibration, limits, rate limits, watchdog and arming between setpoints and frames."""

    def __init__(
        self,
        calibration: Calibration,
        *,
        watchdog_timeout: float = DEFAULT_WATCHDOG_TIMEOUT,
        frame_period: float = FRAME_PERIOD,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not math.isfinite(frame_period) or frame_period <= 0:
            raise ValueError(f'frame period must be positive seconds, got {frame_period}')
        self.calibration = calibration
        self.frame_period = frame_period
        self.counters = DriverCounters()
        self._clock = clock
        self._watchdog = SetpointWatchdog(watchdog_timeout)
        self._lock = threading.Lock()
        n = len(calibration.joints)
        self._lower = calibration.lower
        self._upper = calibration.upper
        self._max_rate = calibration.max_rate
        self._neutral = np.zeros(n)
        self._commanded = np.zeros(n)
        self._setpoint: np.ndarray | None = None
        self._setpoint_stamp = -math.inf
        self._last_frame: float | None = None
        self._armed = False

    @property
    def armed(self) -> bool:
        return self._armed

    def arm(self) -> None:
        """Follow setpoints from now on, starting from the current commanded pose."""
        with self._lock:
            self._armed = True

    def disarm(self) -> None:
        """Return to neutral (rate-limited) and ignore setpoints until armed again."""
        with self._lock:
            self._armed = False

    def setpoint_age(self, now: float | None = None) -> float:
        """Seconds since the last accepted setpoint's stamp; infinite before the first."""
        with self._lock:
            return self._watchdog.age(self._clock() if now is None else now)

    def submit(self, positions: Sequence[float], stamp: float | None = None) -> SubmitResult:
        """Take joint setpoints [rad], in calibration order, valid from `stamp` (default: now)."""
        try:
            values = np.asarray(positions, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f'setpoint positions must be numbers: {exc}') from exc
        with self._lock:
            now = self._clock()
            stamp = now if stamp is None else min(stamp, now)  # a future stamp buys no time
            if values.shape != self._commanded.shape:
                return self._drop(DropReason.WRONG_LENGTH)
            if not (np.all(np.isfinite(values)) and math.isfinite(stamp)):
                return self._drop(DropReason.NON_FINITE)
            if stamp < self._setpoint_stamp:
                return self._drop(DropReason.OUT_OF_ORDER)
            if now - stamp > self._watchdog.timeout:
                return self._drop(DropReason.STALE)
            limited = np.clip(values, self._lower, self._upper)
            clamped = int(np.count_nonzero(limited != values))
            self.counters.clamps += clamped
            self.counters.setpoints += 1
            self._setpoint = limited
            self._setpoint_stamp = stamp
            self._watchdog.feed(stamp)
            return SubmitResult(True, clamped, None)

    def _drop(self, reason: DropReason) -> SubmitResult:
        self.counters.drops[reason] += 1
        return SubmitResult(False, 0, reason)

    def next_frame(self, now: float | None = None) -> FrameCommand:
        """Advance the commanded pose to `now` [s] (default: the clock) and return the frame."""
        with self._lock:
            now = self._clock() if now is None else now
            if self._last_frame is not None and now < self._last_frame:
                raise ValueError(f'frame time went backwards: {now} < {self._last_frame}')
            expired = self._watchdog.check(now)
            self.counters.watchdog_trips = self._watchdog.trips
            following = self._armed and not expired and self._setpoint is not None
            target = self._setpoint if following else self._neutral
            elapsed = 0.0 if self._last_frame is None else now - self._last_frame
            step = self._max_rate * min(elapsed, MAX_STEP_PERIODS * self.frame_period)
            self._commanded = self._commanded + np.clip(target - self._commanded, -step, step)
            self._last_frame = now
            self.counters.frames += 1
            channels = self.calibration.angles_to_channels(self._commanded).channels
            return FrameCommand(channels, tuple(self._commanded.tolist()), self._armed)

    def record_write(self, ok: bool) -> None:
        """Count a frame the link failed to send (the node reports each write's outcome)."""
        if not ok:
            with self._lock:
                self.counters.write_errors += 1
