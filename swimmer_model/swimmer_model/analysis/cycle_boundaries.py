"""When each gait cycle began, from the gait generator's setpoints.

The first setpoint of a cycle comes up to one generator tick (20 ms at 50 Hz) after the
cycle began, a different amount each cycle; with 100 Hz mocap that would move a cycle's
first sample back and forth by two samples. Each setpoint carries its gait phase, so the
true start is stamp - phase / omega, omega from consecutive setpoints of the same gait.
Both the model node (live) and the run report (offline) cut cycles here. Pure Python.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

TWO_PI = 2.0 * math.pi


@dataclass
class CycleBoundaries:
    """Cycle start times [s] and their (cycle index, gait id), in time order."""

    times: list[float] = field(default_factory=list)
    keys: list[tuple[int, str]] = field(default_factory=list)
    _last: tuple[float, float, str] | None = None  # stamp, phase, gait id of the last setpoint

    def add(self, stamp: float, phase: float, cycle: int, gait_id: str) -> None:
        """One setpoint (stamp [s], gait phase [rad]); one older than the last is ignored."""
        if self._last is not None and stamp < self._last[0]:
            return
        last, self._last = self._last, (stamp, phase, gait_id)
        if self.keys and self.keys[-1] == (cycle, gait_id):
            return
        start = stamp
        if last is not None and last[2] == gait_id and stamp > last[0]:
            omega = ((phase - last[1]) % TWO_PI) / (stamp - last[0])
            if omega > 0:
                start = max(stamp - phase / omega, last[0])
        self.times.append(start)
        self.keys.append((cycle, gait_id))

    def at(self, t: float) -> tuple[int, str] | None:
        """The (cycle, gait id) that time t falls in; None before the first setpoint."""
        i = bisect.bisect_right(self.times, t) - 1
        return self.keys[i] if i >= 0 else None
