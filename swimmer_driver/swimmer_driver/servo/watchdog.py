"""Setpoint watchdog: notices when the setpoint stream stops."""

from __future__ import annotations

import math


class SetpointWatchdog:
    """Expires `timeout` seconds after the last `feed`; counts each expiry as one trip.

    Before the first feed it is expired without a trip: nothing has stopped yet.
    Times are seconds on the caller's clock.
    """

    def __init__(self, timeout: float) -> None:
        if not math.isfinite(timeout) or timeout <= 0:
            raise ValueError(f'watchdog timeout must be positive seconds, got {timeout}')
        self.timeout = timeout
        self.trips = 0
        self._last_feed: float | None = None
        self._expired = True

    def feed(self, stamp: float) -> None:
        """A setpoint valid from `stamp` [s] arrived; the watchdog is fresh again."""
        if self._last_feed is None or stamp > self._last_feed:
            self._last_feed = stamp
        self._expired = False

    def check(self, now: float) -> bool:
        """Whether the watchdog is expired at `now` [s]; the first check past expiry trips it."""
        if not self._expired and now - self._last_feed > self.timeout:
            self._expired = True
            self.trips += 1
        return self._expired

    def age(self, now: float) -> float:
        """Seconds since the last setpoint; infinite before the first."""
        return math.inf if self._last_feed is None else now - self._last_feed
