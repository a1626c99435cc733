"""Simulated hobby servos: where the joints really are, given the angles they are told.

Each servo chases its commanded angle like a proportional position loop with a saturated
motor: speed = clip((command - angle) / time_constant, -max_rate, max_rate), so a large
step is a ramp at `max_rate` ending in a first-order approach. The motor stops once the
error is inside the deadband, as a real servo's controller does, so the angle settles within
`deadband` of the command and smaller command changes do not move it.

Each servo can also be imperfect (`ServoErrors`, per servo): it reaches scale * command +
offset instead of the command (a calibration that is off), its output shaft lags the motor
by gear backlash (the output moves only when the motor pushes it, and stays where it was
left when the motor turns back), and its speed limit under load may be below the no-load
figure. Between commands the motor's motion is monotone and has a closed form, so the
output with backlash has one too and `angles(t)` is exact at any t, whatever the caller's
step. Commands arrive from the transmitter thread; queries from a simulated
pool's thread; all access is locked. Times are seconds on the injected clock.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from swimmer_driver.sim.row_file import RowFile, raise_error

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


@dataclass(frozen=True)
class ServoErrors:
    """Per-servo imperfections, one value per servo: offset [rad] and scale of the angle
    reached for a command (scale * command + offset), backlash [rad] (total gear play), and
    max_rate [rad/s], the speed limit under load (None: the servo model's no-load rate)."""

    offset: tuple[float, ...]
    scale: tuple[float, ...]
    backlash: tuple[float, ...]
    max_rate: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        size = len(self.offset)
        for name in ('offset', 'scale', 'backlash', 'max_rate'):
            values = getattr(self, name)
            if values is None:
                continue
            values = tuple(float(v) for v in values)
            object.__setattr__(self, name, values)
            if len(values) != size or not all(map(math.isfinite, values)):
                raise ValueError(f'servo {name} must be {size} finite numbers, got {values!r}')
        if any(v <= 0 for v in self.scale) or any(v < 0 for v in self.backlash):
            raise ValueError('servo scales must be > 0 and backlash >= 0')
        if self.max_rate is not None and any(v <= 0 for v in self.max_rate):
            raise ValueError(f'servo max_rate must be > 0 rad/s, got {self.max_rate}')

    @classmethod
    def none(cls, n_servos: int) -> ServoErrors:
        """Perfect servos."""
        return cls((0.0,) * n_servos, (1.0,) * n_servos, (0.0,) * n_servos)


class ServoSample(NamedTuple):
    """True servo angles [rad] and their commands [rad] at time t [s]."""

    t: float
    angles: np.ndarray
    commands: np.ndarray


def evolve(
    angles: np.ndarray,
    commands: np.ndarray,
    dt: float,
    params: ServoParams,
    max_rate: np.ndarray | None = None,
) -> np.ndarray:
    """Angles [rad] `dt` seconds after starting at `angles` with constant `commands`; the
    speed limit is params.max_rate or, per servo, max_rate [rad/s]."""
    error0 = commands - angles
    size0 = np.abs(error0)
    rate = params.max_rate if max_rate is None else max_rate
    tau = params.time_constant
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
    """From time t: motor angles, the motor's targets, the output angles and the commands."""

    t: float
    angles: np.ndarray
    targets: np.ndarray
    output: np.ndarray
    commands: np.ndarray


class ServoBank:
    """A set of servos (one per joint) commanded together.

    errors: per-servo imperfections (default: none). history_csv: optional path; each
    command appends a row t, angle_<name>..., command_<name>... (output angles); a write the
    disk refuses goes to `on_history_error` once and ends the file (sim/row_file.py).
    """

    def __init__(
        self,
        names: Sequence[str],
        params: ServoParams = HS5685MH,
        *,
        errors: ServoErrors | None = None,
        clock: Callable[[], float] = time.monotonic,
        initial: Sequence[float] | None = None,
        history_csv: str | Path | None = None,
        on_history_error: Callable[[Path, OSError], None] = raise_error,
    ) -> None:
        self.names = tuple(names)
        self.params = params
        self._clock = clock
        start = np.zeros(len(self.names)) if initial is None else np.array(initial, float)
        if start.shape != (len(self.names),):
            raise ValueError(f'need {len(self.names)} initial angles, got {start.shape}')
        self.errors = ServoErrors.none(len(self.names)) if errors is None else errors
        if len(self.errors.offset) != len(self.names):
            raise ValueError(
                f'need imperfections for {len(self.names)} servos, got {len(self.errors.offset)}'
            )
        self._offset = np.array(self.errors.offset)
        self._scale = np.array(self.errors.scale)
        self._half_play = 0.5 * np.array(self.errors.backlash)
        self._max_rate = None if self.errors.max_rate is None else np.array(self.errors.max_rate)
        self._lock = threading.Lock()
        self._segments: deque[_Segment] = deque(maxlen=HISTORY_SEGMENTS)
        self._segments.append(_Segment(clock(), start, start.copy(), start.copy(), start.copy()))
        self._log: RowFile | None = None
        if history_csv is not None:
            header = (
                ['t'] + [f'angle_{n}' for n in self.names] + [f'command_{n}' for n in self.names]
            )
            self._log = RowFile(history_csv, header, on_history_error)

    def command(self, commands: Sequence[float], t: float | None = None) -> None:
        """New commanded angles [rad] from time `t` (default now; never before the last)."""
        values = np.array(commands, dtype=float)
        if values.shape != (len(self.names),) or not np.all(np.isfinite(values)):
            raise ValueError(f'need {len(self.names)} finite commands, got {commands!r}')
        with self._lock:
            t = self._clock() if t is None else t
            last = self._segments[-1]
            t = max(t, last.t)
            motor, output = self._motion(last, t)
            targets = self._scale * values + self._offset
            self._segments.append(_Segment(t, motor, targets, output, values))
            if self._log is not None:
                self._log.write([f'{t:.6f}'] + [f'{a:.6f}' for a in (*output, *values)])

    def _motion(self, segment: _Segment, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Motor and output angles at t within a segment: the motor's path is monotone, so
        the output is its segment-start value pushed along by the motor, within the play."""
        motor = evolve(segment.angles, segment.targets, t - segment.t, self.params, self._max_rate)
        output = np.clip(segment.output, motor - self._half_play, motor + self._half_play)
        return motor, output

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
            return ServoSample(t, self._motion(segment, t)[1], segment.commands.copy())

    def angles(self, t: float | None = None) -> np.ndarray:
        """True angles [rad] at `t` (default now)."""
        return self.sample(t).angles

    def close(self) -> None:
        """Flush and close the history CSV, if any."""
        with self._lock:
            if self._log is not None:
                self._log.close()
                self._log = None
