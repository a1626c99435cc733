"""The mocap bridge's health over each diagnostics period: rate, losses, latency, per-link
tracking quality (mean marker error, frames untracked, yaw jumps refused), frames dropped by
the input's checks, input failures (ERROR: the input path failed and was restarted) and the
input's model definitions (ERROR when stale or inconsistent).

`record` is called from the thread that publishes states, `report` from the diagnostics
timer; a lock keeps the interval's numbers consistent between them.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swimmer_driver.mocap.tracker import TrackedState, TrackerStats

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
MS_PER_S = 1000.0


@dataclass(frozen=True)
class InputCounters:
    """Totals an input reports: frames it dropped as bad, failures of its path, whether it
    is still receiving, and what is wrong with its model definitions ('' if nothing)."""

    rejected: int = 0
    failures: int = 0
    receiving: bool = True
    definitions_problem: str = ''


@dataclass(frozen=True)
class HealthReport:
    """One diagnostics status: level (OK, WARN, ERROR), a summary and key/value pairs."""

    level: int
    message: str
    values: tuple[tuple[str, str], ...]


class BridgeHealth:
    """Accumulates published states between reports."""

    def __init__(
        self, link_names: tuple[str, ...], clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.link_names = link_names
        self._clock = clock
        self._lock = threading.Lock()
        self._since = clock()
        self._states = 0
        self._invalid = 0
        self._untracked = np.zeros(len(link_names), dtype=int)
        self._jumps = np.zeros(len(link_names), dtype=int)
        self._error_sum = np.zeros(len(link_names))
        self._error_count = np.zeros(len(link_names), dtype=int)
        self._ages: list[float] = []
        self._latencies: list[float] = []
        self._dropped_before = 0
        self._input_before = InputCounters()

    def record(self, state: TrackedState, age: float) -> None:
        """A state was published `age` [s] after its stamp."""
        with self._lock:
            self._states += 1
            self._invalid += not state.valid
            self._untracked += ~state.link_valid
            self._jumps += state.link_tracked & ~state.link_valid
            reported = np.isfinite(state.mean_errors)
            self._error_sum += np.where(reported, state.mean_errors, 0.0)
            self._error_count += reported
            self._ages.append(age)
            self._latencies.append(state.latency)

    def report(
        self,
        tracker: TrackerStats,
        input_status: dict[str, str],
        counters: InputCounters = InputCounters(),
    ) -> HealthReport:
        """The interval since the last report; starts the next one."""
        now = self._clock()
        with self._lock:
            elapsed, self._since = max(now - self._since, 1e-9), now
            states, invalid, untracked = self._states, self._invalid, self._untracked.copy()
            jumps, ages, latencies = self._jumps.copy(), self._ages, self._latencies
            count = self._error_count
            with np.errstate(invalid='ignore', divide='ignore'):
                errors = np.where(count > 0, self._error_sum / count, np.nan)
            self._states = self._invalid = 0
            self._untracked[:] = 0
            self._jumps[:] = 0
            self._error_sum[:] = 0.0
            self._error_count[:] = 0
            self._ages, self._latencies = [], []
        before, self._input_before = self._input_before, counters
        rejected = counters.rejected - before.rejected
        failures = counters.failures - before.failures
        dropped, self._dropped_before = (
            tracker.dropped_frames - self._dropped_before,
            tracker.dropped_frames,
        )
        lost = [
            f'{name} ({count})'
            for name, count in zip(self.link_names, untracked, strict=True)
            if count
        ]
        values = (
            ('rate [Hz]', f'{states / elapsed:.1f}'),
            ('states', str(states)),
            ('invalid states', str(invalid)),
            ('untracked links', ', '.join(lost)),
            *(
                (f'{name} mean marker error [mm]', _ms(error))
                for name, error in zip(self.link_names, errors, strict=True)
            ),
            (
                'yaw jumps refused',
                ', '.join(
                    f'{name} ({count})'
                    for name, count in zip(self.link_names, jumps, strict=True)
                    if count
                ),
            ),
            ('rejected frames', str(rejected)),
            ('input failures', str(failures)),
            ('dropped frames', str(dropped)),
            ('dropped frames total', str(tracker.dropped_frames)),
            ('stream restarts total', str(tracker.restarts)),
            ('age at publish p50 [ms]', _ms(np.median(ages) if ages else math.nan)),
            ('age at publish max [ms]', _ms(max(ages, default=math.nan))),
            ('tracker latency mean [ms]', _ms(np.mean(latencies) if latencies else math.nan)),
            *input_status.items(),
        )
        if not counters.receiving:
            return HealthReport(ERROR, 'mocap input stopped', values)
        if failures:
            return HealthReport(ERROR, f'mocap input failed {failures} times: restarted', values)
        if counters.definitions_problem:
            return HealthReport(ERROR, counters.definitions_problem, values)
        if not states:
            return HealthReport(ERROR, 'no mocap frames', values)
        if invalid or dropped or rejected:
            return HealthReport(
                WARN,
                f'{invalid} invalid states, {dropped} dropped frames, {rejected} bad frames',
                values,
            )
        return HealthReport(OK, 'tracking', values)


def _ms(seconds: float) -> str:
    return f'{seconds * MS_PER_S:.3f}'
