"""Servo driver core: setpoints in, the channel values of the next MULTI frame out.

A plain class with an injected clock, driven by the servo_driver node (or a test):

- `submit(positions, stamp, velocities)` takes joint setpoints [rad] for the time `stamp`
  (and, optionally, the joint rates there [rad/s]). Non-finite or wrong-length setpoints
  are dropped, setpoints older than the watchdog timeout or older than the last accepted
  one are dropped, out-of-range angles are clamped to the joint limits and rates beyond a
  joint's max rate to that rate; all of it is counted.
- Time-stamped commands: the setpoints are samples of the commanded trajectory, and each
  frame carries that trajectory at the frame's own time, not the last value received.
  Between two samples it is interpolated (cubic Hermite with their rates, linear without);
  past the newest one it follows that sample's rate for at most EXTRAPOLATION_LIMIT, then
  holds; before the first it holds the first. A generator that publishes ahead is
  interpolated; one that publishes for the present is carried over the wait for the frame.
- `next_frame(now)` moves the commanded angles toward the target at each joint's max rate
  and returns the frame's channels. The target is the trajectory at `now` while armed and
  the setpoint watchdog is fresh, otherwise the neutral pose (0 rad). The driver starts
  disarmed, at neutral; arming starts from wherever the commanded angles are, so motion
  after arming, after a watchdog trip or after disarming is always rate-limited. A watchdog
  trip (the setpoint stream stopped) is counted whether armed or not.
- `record_write(ok, now)` tells the core whether the frame reached the port. A frame that did
  not go out moved nothing: the commanded pose goes back to the pose last written. When no
  frame has gone out for longer than the receiver's failsafe timeout (port lost, frame loop
  stalled), the receiver holds its failsafe pose (neutral, or the last frame with a `hold`
  failsafe), and the next frames ramp from that pose. The first frame after frames that did
  not reach the receiver moves at most one frame period's worth of rate limit, however late
  it is, so no frame on the wire ever steps further than one frame's rate limit from what
  the servos hold.

Setpoint stamps and frame times are seconds on the core's clock.
"""

from __future__ import annotations

import enum
import math
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from swimmer_driver.servo.calibration import Calibration
from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.servo.watchdog import SetpointWatchdog

DEFAULT_WATCHDOG_TIMEOUT = 0.2
"""Seconds without a setpoint before the driver returns to neutral."""
DEFAULT_FAILSAFE_TIMEOUT = 0.1
"""Seconds without a frame before the receiver goes to its failsafe pose (the simulated
receiver's default; a DSM receiver's is about a frame loss of this order)."""
EXTRAPOLATION_LIMIT = 0.05
"""Seconds past the newest setpoint's stamp that its rate still carries the command
(2.5 periods of a 50 Hz stream); then the command holds."""
LOOKAHEAD_LIMIT = 0.5
"""Seconds ahead of now a setpoint's stamp may place it; further is taken as this far (a
clock error, not a plan)."""
MAX_STEP_PERIODS = 2.0
"""A late frame moves at most this many frame periods' worth of rate limit, so a stall never
becomes one big step (the first frame after frames that did not go out: one period)."""


class FailsafePose(enum.StrEnum):
    """What the receiver holds when frames stop: its neutral preset, or the last frame."""

    NEUTRAL = 'neutral'
    HOLD = 'hold'


class DropReason(enum.StrEnum):
    """Why a setpoint was not used."""

    NON_FINITE = 'non_finite'
    WRONG_LENGTH = 'wrong_length'
    STALE = 'stale'
    OUT_OF_ORDER = 'out_of_order'
    FOREIGN_GAIT = 'foreign_gait'  # a gait id that is not this session's
    FOREIGN_PUBLISHER = 'foreign_publisher'  # an idle setpoint while an outsider publishes
    UNSIGNED = 'unsigned'  # no tag of the session's command key


@dataclass
class DriverCounters:
    """Diagnostics counters, monotonic over the driver's life."""

    frames: int = 0
    write_errors: int = 0
    setpoints: int = 0
    clamps: int = 0
    rate_clamps: int = 0  # joint rates beyond the joint's max rate, clamped to it
    watchdog_trips: int = 0
    failsafe_restarts: int = 0  # ramps restarted from the failsafe pose after a frame gap
    drops: Counter[DropReason] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, int]:
        """Flat name -> count mapping, e.g. for diagnostic_msgs key/values."""
        flat = {
            'frames': self.frames,
            'write_errors': self.write_errors,
            'setpoints': self.setpoints,
            'clamps': self.clamps,
            'rate_clamps': self.rate_clamps,
            'watchdog_trips': self.watchdog_trips,
            'failsafe_restarts': self.failsafe_restarts,
            'drops': sum(self.drops.values()),
        }
        flat.update({f'drops_{reason.value}': self.drops[reason] for reason in DropReason})
        return flat


class SubmitResult(NamedTuple):
    """Outcome of one `submit`: accepted or the drop reason, and how many joints' angles and
    rates were clamped."""

    accepted: bool
    clamped: int
    reason: DropReason | None
    rates_clamped: int = 0


class FrameCommand(NamedTuple):
    """What to send next: 16 channel values, the commanded joint angles [rad], armed state."""

    channels: tuple[int, ...]
    commanded_angles: tuple[float, ...]
    armed: bool


class _Sample(NamedTuple):
    """One accepted setpoint: the time it is for [s], the angles [rad], the rates [rad/s]."""

    stamp: float
    position: np.ndarray
    velocity: np.ndarray | None


def _between(a: _Sample, b: _Sample, t: float) -> np.ndarray:
    """The trajectory at a.stamp < t < b.stamp: cubic Hermite through both samples with their
    rates, linear when either has none."""
    span = b.stamp - a.stamp
    s = (t - a.stamp) / span
    if a.velocity is None or b.velocity is None:
        return a.position + s * (b.position - a.position)
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * a.position + h10 * span * a.velocity + h01 * b.position + h11 * span * b.velocity


class ServoDriverCore:
    """Calibration, limits, rate limits, watchdog and arming between setpoints and frames."""

    def __init__(
        self,
        calibration: Calibration,
        *,
        watchdog_timeout: float = DEFAULT_WATCHDOG_TIMEOUT,
        frame_period: float = FRAME_PERIOD,
        clock: Callable[[], float] = time.monotonic,
        failsafe: FailsafePose = FailsafePose.NEUTRAL,
        failsafe_timeout: float = DEFAULT_FAILSAFE_TIMEOUT,
    ) -> None:
        if not math.isfinite(frame_period) or frame_period <= 0:
            raise ValueError(f'frame period must be positive seconds, got {frame_period}')
        if not math.isfinite(failsafe_timeout) or failsafe_timeout <= 0:
            raise ValueError(f'failsafe timeout must be positive seconds, got {failsafe_timeout}')
        self.calibration = calibration
        self.failsafe = FailsafePose(failsafe)
        self.failsafe_timeout = failsafe_timeout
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
        self._trajectory: deque[_Sample] = deque()  # accepted setpoints, by stamp
        self._setpoint_stamp = -math.inf
        self._last_frame: float | None = None
        self._held = np.zeros(n)  # the pose of the last frame that reached the port
        self._last_write: float | None = None  # when it did
        self._resuming = False  # frames did not reach the receiver: the next moves one period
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

    def submit(
        self,
        positions: Sequence[float],
        stamp: float | None = None,
        velocities: Sequence[float] = (),
    ) -> SubmitResult:
        """Take joint setpoints [rad], in calibration order, for the time `stamp` (default:
        now), with the joint rates there [rad/s] if given (empty: none)."""
        try:
            values = np.asarray(positions, dtype=float)
            rates = np.asarray(velocities, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f'setpoint positions and velocities must be numbers: {exc}') from exc
        with self._lock:
            now = self._clock()
            stamp = now if stamp is None else min(stamp, now + LOOKAHEAD_LIMIT)
            if (
                values.shape != self._commanded.shape
                or rates.size
                and (rates.shape != values.shape)
            ):
                return self._drop(DropReason.WRONG_LENGTH)
            finite = np.all(np.isfinite(values)) and np.all(np.isfinite(rates))
            if not (finite and math.isfinite(stamp)):
                return self._drop(DropReason.NON_FINITE)
            if stamp < self._setpoint_stamp:
                return self._drop(DropReason.OUT_OF_ORDER)
            if now - stamp > self._watchdog.timeout:
                return self._drop(DropReason.STALE)
            limited = np.clip(values, self._lower, self._upper)
            clamped = int(np.count_nonzero(limited != values))
            bounded = np.clip(rates, -self._max_rate, self._max_rate) if rates.size else None
            rates_clamped = 0 if bounded is None else int(np.count_nonzero(bounded != rates))
            self.counters.clamps += clamped
            self.counters.rate_clamps += rates_clamped
            self.counters.setpoints += 1
            self._trajectory.append(_Sample(stamp, limited, bounded))
            self._prune(now)
            self._setpoint_stamp = stamp
            self._watchdog.feed(min(stamp, now))  # a future stamp buys no time
            return SubmitResult(True, clamped, None, rates_clamped)

    def _target(self, now: float) -> np.ndarray:
        """The commanded trajectory at `now`, within the joint limits."""
        self._prune(now)
        samples = self._trajectory
        first = samples[0]
        if now <= first.stamp:
            return first.position
        if len(samples) == 1:
            if first.velocity is None:
                return first.position
            carried = first.velocity * min(now - first.stamp, EXTRAPOLATION_LIMIT)
            return np.clip(first.position + carried, self._lower, self._upper)
        return np.clip(_between(first, samples[1], now), self._lower, self._upper)

    def _prune(self, now: float) -> None:
        """Drop the samples before the last one at or before `now`: no frame needs them."""
        samples = self._trajectory
        while len(samples) >= 2 and samples[1].stamp <= now:
            samples.popleft()

    def refuse(self, reason: DropReason) -> SubmitResult:
        """Count a setpoint the node refused before submitting (not this session's)."""
        with self._lock:
            return self._drop(reason)

    def _drop(self, reason: DropReason) -> SubmitResult:
        self.counters.drops[reason] += 1
        return SubmitResult(False, 0, reason)

    def next_frame(self, now: float | None = None) -> FrameCommand:
        """Advance the commanded pose to `now` [s] (default: the clock) and return the frame."""
        with self._lock:
            now = self._clock() if now is None else now
            if self._last_frame is not None and now < self._last_frame:
                raise ValueError(f'frame time went backwards: {now} < {self._last_frame}')
            self._restart_after_gap(now)
            expired = self._watchdog.check(now)
            self.counters.watchdog_trips = self._watchdog.trips
            if expired:
                self._trajectory.clear()  # a stream that stopped plans nothing any more
            following = self._armed and not expired and bool(self._trajectory)
            target = self._target(now) if following else self._neutral
            elapsed = 0.0 if self._last_frame is None else now - self._last_frame
            periods = 1.0 if self._resuming else MAX_STEP_PERIODS
            step = self._max_rate * min(elapsed, periods * self.frame_period)
            self._commanded = self._commanded + np.clip(target - self._commanded, -step, step)
            self._last_frame = now
            self.counters.frames += 1
            channels = self.calibration.angles_to_channels(self._commanded).channels
            return FrameCommand(channels, tuple(self._commanded.tolist()), self._armed)

    def _restart_after_gap(self, now: float) -> None:
        """After no frame went out for the failsafe timeout, start from the failsafe pose."""
        if self._last_write is None or now - self._last_write <= self.failsafe_timeout:
            return
        if self.failsafe is FailsafePose.NEUTRAL and np.any(self._held != self._neutral):
            self._held = self._neutral.copy()
            self.counters.failsafe_restarts += 1
        self._commanded = self._held.copy()
        self._last_write = None  # until the next frame goes out, the receiver holds _held
        self._resuming = True

    def record_write(self, ok: bool, now: float | None = None) -> None:
        """Whether the last frame from `next_frame` reached the port (at `now`, default the
        clock). One that did not moved nothing: the next frame starts from the pose held."""
        with self._lock:
            if ok:
                self._held = self._commanded.copy()
                self._last_write = self._clock() if now is None else now
            else:
                self.counters.write_errors += 1
                self._commanded = self._held.copy()
            self._resuming = not ok
