"""Simulated hobby servos: where the joints really are, given the angles they are told.

Each servo chases its commanded angle like a proportional position loop with a saturated
motor: speed = clip((command - angle) / time_constant, -max_rate, max_rate), so a large
step is a ramp at `max_rate` ending in a first-order approach. The motor stops once the
error is inside the deadband, as a real servo's controller does, so the angle settles within
`deadband` of the command and smaller command changes do not move it.

Between commands the motion has a closed form, so `angles(t)` is exact at any t, whatever
the caller's step. Commands arrive from the transmitter thread; queries from a simulated
pool's thread; all access is locked. Times are seconds on the injected clock.
"""

from __future__ import annotations

import bisect
import csv
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

HS5685MH_SECONDS_PER_60_DEG = 0.17
"""Hitec HS-5685MH no-load speed, about 0.17 s per 60 degrees."""
HS5685MH_MAX_RATE = math.radians(60.0) / HS5685MH_SECONDS_PER_60_DEG
"""The same as a rate [rad/s], about 6.16."""
DEFAULT_TIME_CONSTANT = 0.03
"""Time constant [s] of the approach to the command once off the rate limit."""
DEFAULT_DEADBAND = 0.005
"""Deadband [rad]: a few microseconds of pulse width at the calibrated travel."""
HISTORY_SEGMENTS = 2048
"""Commands kept for queries into the past: over 20 s of 11 ms frames."""


@dataclass(frozen=True)
class ServoParams:
    """Dynamics of one servo model: max_rate [rad/s], time_constant [s], deadband [rad]."""

    max_rate: float = HS5685MH_MAX_RATE
    time_constant: float = DEFAULT_TIME_CONSTANT
    deadband: float = DEFAULT_DEADBAND

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_rate) and self.max_rate > 0):
            raise ValueError(f'max_rate must be positive, got {self.max_rate}')
        for name in ('time_constant', 'deadband'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be >= 0, got {value}')


HS5685MH = ServoParams()
"""The default parameters: an HS-5685MH with the default lag and deadband."""


class ServoSample(NamedTuple):
    """True servo angles [rad] and their commands [rad] at time t [s]."""

    t: float
    angles: np.ndarray
    commands: np.ndarray


def evolve(angles: np.ndarray, commands: np.ndarray, dt: float, params: ServoParams) -> np.ndarray:
    """Angles [rad] `dt` seconds after starting at `angles` with constant `commands`."""
    error0 = commands - angles
    size0 = np.abs(error0)
    rate, tau = params.max_rate, params.time_constant
    lag_band = rate * tau  # below this error the lag, not the rate limit, sets the speed
    ramp_time = np.maximum(size0 - lag_band, 0.0) / rate
    ramped = size0 - rate * dt
    lag_time = np.maximum(dt - ramp_time, 0.0)
    decay = np.exp(-lag_time / tau) if tau > 0 else np.zeros_like(lag_time)
    lagged = np.minimum(size0, lag_band) * decay
    size = np.where(dt <= ramp_time, ramped, lagged)
    moving = size0 > params.deadband
    size = np.where(moving, np.maximum(size, params.deadband), size0)
    return commands - np.sign(error0) * size


class _Segment(NamedTuple):
    t: float
    angles: np.ndarray
    commands: np.ndarray


class ServoBank:
    """A set of servos (one per joint) commanded together.

    history_csv: optional path; each command appends a row t, angle_<name>..., command_<name>...
    """

    def __init__(
        self,
        names: Sequence[str],
        params: ServoParams = HS5685MH,
        *,
        clock: Callable[[], float] = time.monotonic,
        initial: Sequence[float] | None = None,
        history_csv: str | Path | None = None,
    ) -> None:
        self.names = tuple(names)
        self.params = params
        self._clock = clock
        start = np.zeros(len(self.names)) if initial is None else np.array(initial, float)
        if start.shape != (len(self.names),):
            raise ValueError(f'need {len(self.names)} initial angles, got {start.shape}')
        self._lock = threading.Lock()
        self._segments: deque[_Segment] = deque(maxlen=HISTORY_SEGMENTS)
        self._segments.append(_Segment(clock(), start, start.copy()))
        self._log_file = None
        self._log = None
        if history_csv is not None:
            # Open for the bank's lifetime (closed by close()); line-buffered so the log can be
            # read while it grows and a killed process leaves whole rows.
            self._log_file = open(  # noqa: SIM115
                history_csv, 'w', newline='', encoding='utf-8', buffering=1
            )
            self._log = csv.writer(self._log_file)
            self._log.writerow(
                ['t'] + [f'angle_{n}' for n in self.names] + [f'command_{n}' for n in self.names]
            )

    def command(self, commands: Sequence[float], t: float | None = None) -> None:
        """New commanded angles [rad] from time `t` (default now; never before the last)."""
        values = np.array(commands, dtype=float)
        if values.shape != (len(self.names),) or not np.all(np.isfinite(values)):
            raise ValueError(f'need {len(self.names)} finite commands, got {commands!r}')
        with self._lock:
            t = self._clock() if t is None else t
            last = self._segments[-1]
            t = max(t, last.t)
            angles = evolve(last.angles, last.commands, t - last.t, self.params)
            self._segments.append(_Segment(t, angles, values))
            if self._log is not None:
                self._log.writerow([f'{t:.6f}'] + [f'{a:.6f}' for a in (*angles, *values)])

    def sample(self, t: float | None = None) -> ServoSample:
        """True angles and commands at `t` (default now); raises for t before the history."""
        with self._lock:
            t = self._clock() if t is None else t
            segments = self._segments
            if t >= segments[-1].t:
                segment = segments[-1]
            else:
                index = bisect.bisect_right(segments, t, key=lambda s: s.t) - 1
                if index < 0:
                    raise ValueError(f't = {t} precedes the kept history from {segments[0].t}')
                segment = segments[index]
            angles = evolve(segment.angles, segment.commands, t - segment.t, self.params)
            return ServoSample(t, angles, segment.commands.copy())

    def angles(self, t: float | None = None) -> np.ndarray:
        """True angles [rad] at `t` (default now)."""
        return self.sample(t).angles

    def close(self) -> None:
        """Flush and close the history CSV, if any."""
        with self._lock:
            if self._log_file is not None:
                self._log_file.close()
                self._log_file = self._log = None
