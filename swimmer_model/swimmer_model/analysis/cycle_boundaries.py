"""When each gait cycle began, and whether it is a cycle to take numbers from.

The first setpoint of a cycle comes up to one generator tick (20 ms at 50 Hz) after the
cycle began, a different amount each cycle; with 100 Hz mocap that would move a cycle's
first sample back and forth by two samples. Each setpoint carries its gait phase, so the
true start is stamp - phase / omega, omega from consecutive setpoints of the same gait.

A cycle is usable (its numbers go into means, fits and sweeps) when the gait ran steadily
through it: every setpoint at full amplitude (no ramp, no pause), one frequency, and the
cycles before and after it of the same gait at the same frequency (so no transient from a
gait change leaks in). Everything else is still cut and shown, with the reason. The model
node (live), the run report and the sweep (offline) all use this one definition. Pure Python.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

TWO_PI = 2.0 * math.pi
# swimmer_msgs/JointSetpoints STATE_ constants
STATE_IDLE, STATE_RAMP_IN, STATE_RUNNING, STATE_RAMP_OUT, STATE_PAUSED = range(5)
STATE_REASONS = {
    STATE_IDLE: 'no gait',
    STATE_RAMP_IN: 'ramp in',
    STATE_RAMP_OUT: 'ramp out',
    STATE_PAUSED: 'paused',
}
# Relative difference that makes two frequencies different: above the estimate's jitter from
# stamps (1e-5), below any deliberate change.
FREQUENCY_RTOL = 1e-3


@dataclass
class CycleInfo:
    """One cycle as its setpoints describe it."""

    index: int  # the generator's cycle counter
    gait_id: str
    start: float  # [s]
    states: set[int] = field(default_factory=set)  # JointSetpoints STATE_ values seen
    frequencies: list[float] = field(default_factory=list)  # [Hz] distinct, from the phases
    gait: object = None  # the caller's gait description carried by the setpoints, if any

    @property
    def key(self) -> tuple[int, str]:
        return self.index, self.gait_id


@dataclass
class CycleBoundaries:
    """Cycle starts and their setpoint information, in time order."""

    cycles: list[CycleInfo] = field(default_factory=list)
    times: list[float] = field(default_factory=list)  # cycle starts [s], for bisection
    _last: tuple[float, float, str] | None = None  # stamp, phase, gait id of the last setpoint

    @property
    def keys(self) -> list[tuple[int, str]]:
        return [c.key for c in self.cycles]

    def add(
        self,
        stamp: float,
        phase: float,
        cycle: int,
        gait_id: str,
        state: int = STATE_RUNNING,
        gait: object = None,
        frequency: float | None = None,
    ) -> None:
        """One setpoint (stamp [s], gait phase [rad]); one older than the last is ignored.

        gait is kept as the cycle's description; frequency [Hz] is the gait's if the setpoint
        carries it (else estimated from consecutive phases).
        """
        if self._last is not None and stamp < self._last[0]:
            return
        last, self._last = self._last, (stamp, phase, gait_id)
        omega = None
        if last is not None and last[2] == gait_id and stamp > last[0]:
            omega = ((phase - last[1]) % TWO_PI) / (stamp - last[0])
        if not self.cycles or self.cycles[-1].key != (cycle, gait_id):
            start = stamp
            if omega is not None and omega > 0:
                start = max(stamp - phase / omega, last[0])
            self.cycles.append(CycleInfo(cycle, gait_id, start))
            self.times.append(start)
        info = self.cycles[-1]
        info.states.add(int(state))
        if gait is not None:
            info.gait = gait
        if not (frequency and frequency > 0) and omega is not None and omega > 0:
            frequency = omega / TWO_PI
        steady = frequency and frequency > 0 and state != STATE_PAUSED
        if steady and not any(_same(frequency, f) for f in info.frequencies):
            info.frequencies.append(frequency)

    def at(self, t: float) -> int | None:
        """Position in `cycles` of the cycle that time t [s] falls in; None before the first."""
        i = bisect.bisect_right(self.times, t) - 1
        return i if i >= 0 else None

    def exclusion(self, i: int) -> str:
        """Why the i-th cycle is not usable ('' if it is); needs the next cycle begun."""
        info = self.cycles[i]
        if not info.gait_id:
            return 'no gait'
        for state in (STATE_PAUSED, STATE_RAMP_IN, STATE_RAMP_OUT, STATE_IDLE):
            if state in info.states:
                return STATE_REASONS[state]
        if len(info.frequencies) > 1:
            return 'frequency change'
        if i == 0:
            return 'first recorded cycle'
        if i + 1 >= len(self.cycles):
            return 'not finished'
        before, after = self.cycles[i - 1], self.cycles[i + 1]
        if before.gait_id != info.gait_id:
            return 'after a gait change'
        if after.gait_id != info.gait_id:
            return 'before a gait change'
        mine = info.frequencies[:1]
        if len(before.frequencies) > 1 or _differ(before.frequencies[-1:], mine):
            return 'after a frequency change'  # the change, or the cycle it was in, before
        if _differ(after.frequencies[:1], mine):
            return 'before a frequency change'
        return ''


def _differ(a: list[float], b: list[float]) -> bool:
    return bool(a and b) and not _same(a[0], b[0])


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= FREQUENCY_RTOL * max(abs(a), abs(b))
