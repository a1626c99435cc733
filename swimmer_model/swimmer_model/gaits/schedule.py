"""The gait generator's core: which gait runs, where in its cycle, ramps, stop and pause.

The schedule keeps its own gait phase s [rad] and advances it by 2*pi*f*dt each step, so a
frequency change keeps the phase (and the joint angles) continuous. The shape is a library
gait at unit angular frequency wrapped in an `AmplitudeRamp`, evaluated at s: ramps in and
out last whole cycles whatever the frequency. A new gait while one runs waits until the
current one has ramped out to the neutral shape, so the joints never jump. Pure Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from swimmer_model.config.robot import RobotConfig
from swimmer_model.gaits.families import (
    GAIT_FAMILIES,
    AmplitudeRamp,
    Gait,
    HarmonicGait,
    ThreeLinkHarmonic,
    TravellingWave,
)

TWO_PI = 2.0 * math.pi
CHECK_SAMPLES_PER_CYCLE = 256  # samples per cycle when checking a gait against the limits
MAX_STEP = 0.5  # [s]: a longer gap between steps (a stalled clock) is not followed


class GaitState(IntEnum):
    """Matches the STATE_ constants of swimmer_msgs/JointSetpoints."""

    IDLE = 0
    RAMP_IN = 1
    RUNNING = 2
    RAMP_OUT = 3
    PAUSED = 4


class GaitRefused(ValueError):
    """A gait the robot cannot follow; the message says why, `key` which gait field to change
    and `allowed` what would do."""

    def __init__(self, message: str, key: str = '', allowed: str = '') -> None:
        super().__init__(message)
        self.key = key
        self.allowed = allowed


@dataclass(frozen=True)
class GaitSpec:
    """A gait as the ROS interface describes it (swimmer_msgs/Gait, parameters)."""

    family: str
    amplitude: float = 0.0
    frequency: float = 0.25  # [Hz]
    phase: float = 0.0  # [rad]
    offset: float = 0.0  # [rad]
    amplitudes: tuple[float, ...] = ()
    phases: tuple[float, ...] = ()
    offsets: tuple[float, ...] = ()
    ramp_cycles: int = 1
    cycles: int = 0  # at full amplitude; 0 = until stopped

    def shape(self, n_joints: int) -> Gait:
        """The periodic shape at unit angular frequency (period 2*pi in s)."""
        if self.family == 'harmonic_3link':
            if n_joints != 2:
                raise GaitRefused(
                    f'the 3-link harmonic gait needs 2 joints, the robot has {n_joints}',
                    'family',
                    'travelling_wave or harmonic',
                )
            return ThreeLinkHarmonic(self.amplitude, self.phase, self.offset)
        if self.family == 'travelling_wave':
            return TravellingWave(n_joints, self.amplitude, self.phase)
        if self.family == 'harmonic':
            if not (len(self.amplitudes) == len(self.phases) == n_joints):
                raise GaitRefused(
                    f'the harmonic gait needs {n_joints} amplitudes and phases',
                    'amplitudes',
                    f'{n_joints} amplitudes and {n_joints} phases',
                )
            offsets = self.offsets or (0.0,) * n_joints
            return HarmonicGait(self.amplitudes, self.phases, offsets)
        raise GaitRefused(f'unknown gait family {self.family!r}', 'family', str(GAIT_FAMILIES))

    def ramped(self, n_joints: int) -> AmplitudeRamp:
        hold = self.cycles if self.cycles > 0 else None
        return AmplitudeRamp(self.shape(n_joints), self.ramp_cycles, hold)


def check_feasible(spec: GaitSpec, robot: RobotConfig) -> AmplitudeRamp:
    """The ramped gait if the robot's joint and rate limits allow it, else GaitRefused."""
    if not (math.isfinite(spec.frequency) and spec.frequency > 0):
        raise GaitRefused(f'frequency must be positive and finite, got {spec.frequency}')
    if spec.ramp_cycles < 0 or spec.cycles < 0:
        raise GaitRefused('ramp_cycles and cycles must be non-negative')
    try:
        gait = spec.ramped(robot.swimmer.n_joints)
    except ValueError as error:
        raise GaitRefused(str(error)) from None
    # Ramp in, one cycle at full amplitude, ramp out: every angle and rate the gait reaches.
    sample = AmplitudeRamp(gait.gait, gait.ramp_cycles, 1, gait.neutral)
    cycles = 2 * spec.ramp_cycles + 1
    s = np.linspace(0.0, TWO_PI * cycles, CHECK_SAMPLES_PER_CYCLE * cycles, endpoint=False)
    theta = sample.theta(s)
    rate = np.abs(sample.theta_dot(s)) * TWO_PI * spec.frequency
    for j, name in enumerate(robot.joint_names):
        low, high = theta[:, j].min(), theta[:, j].max()
        if low < robot.lower[j] or high > robot.upper[j]:
            raise GaitRefused(
                f'{name} would reach [{low:.3f}, {high:.3f}] rad, beyond its limits',
                'amplitudes' if spec.family == 'harmonic' else 'amplitude',
                f'{name} within [{robot.lower[j]:.3f}, {robot.upper[j]:.3f}] rad '
                '(amplitude and offset together)',
            )
        if rate[:, j].max() > robot.max_rate[j]:
            raise GaitRefused(
                f'{name} would move at {rate[:, j].max():.2f} rad/s, beyond its rate limit',
                'frequency',
                f'a peak rate 2 pi f amplitude of {name} <= {robot.max_rate[j]:.2f} rad/s',
            )
    return gait


@dataclass(frozen=True)
class Setpoint:
    """One step of the schedule: what the gait generator publishes."""

    position: np.ndarray  # [rad]
    velocity: np.ndarray  # [rad/s]
    phase: float  # [rad] in [0, 2*pi)
    cycle: int
    state: GaitState
    gait_id: str
    spec: GaitSpec | None = None  # the active gait, None when idle


@dataclass
class _Active:
    spec: GaitSpec
    gait: AmplitudeRamp
    gait_id: str
    s: float = 0.0  # gait phase [rad], unbounded
    paused: bool = False
    stopping: bool = False


@dataclass
class GaitSchedule:
    """Steps the active gait in time; commands start, stop, pause, resume, set_frequency.

    Gait ids are '<family>-<n>', or '<source>/<family>-<n>' with a `source` (a session's run
    id), so a driver can tell its session's gaits from anyone else's."""

    robot: RobotConfig
    source: str = ''
    _active: _Active | None = None
    _pending: _Active | None = None
    _last_time: float | None = None
    _last_cycle: int = 0
    _count: int = 0
    _neutral: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self._neutral = np.zeros(self.robot.swimmer.n_joints)

    def start(self, spec: GaitSpec) -> str:
        """Check and start spec (after the current gait ramps out); return its gait id."""
        gait = check_feasible(spec, self.robot)
        self._count += 1
        prefix = f'{self.source}/' if self.source else ''
        entry = _Active(spec, gait, f'{prefix}{spec.family}-{self._count}')
        if self._active is None:
            self._active = entry
        else:
            self._pending = entry
            self.stop()
        return entry.gait_id

    def stop(self) -> None:
        """Ramp out to the neutral shape from the next whole-cycle boundary."""
        active = self._active
        if active is not None and not active.stopping:
            active.gait = active.gait.stopped_at(active.s)
            active.stopping = True
            active.paused = False

    def pause(self, paused: bool = True) -> None:
        """Freeze (or continue) the phase; the shape is held."""
        if self._active is not None:
            self._active.paused = paused

    def set_frequency(self, frequency: float) -> None:
        """Change the frequency now; the phase stays continuous."""
        if not (math.isfinite(frequency) and frequency > 0):
            raise GaitRefused(f'frequency must be positive and finite, got {frequency}')
        for entry in (self._active, self._pending):
            if entry is not None:
                check_feasible(replace(entry.spec, frequency=frequency), self.robot)
        for entry in (self._active, self._pending):
            if entry is not None:
                entry.spec = replace(entry.spec, frequency=frequency)

    def step(self, now: float) -> Setpoint:
        """Advance to time now [s] (ROS time) and return the setpoint for it."""
        dt = 0.0 if self._last_time is None else now - self._last_time
        self._last_time = now
        dt = min(max(dt, 0.0), MAX_STEP)
        active = self._active
        if active is not None and not active.paused:
            active.s += TWO_PI * active.spec.frequency * dt
            if active.s >= active.gait.duration:  # unit angular frequency: s is gait time
                self._active, self._pending = self._pending, None
                active = self._active
        if active is None:
            return Setpoint(
                self._neutral.copy(),
                np.zeros_like(self._neutral),
                0.0,
                self._last_cycle,
                GaitState.IDLE,
                '',
            )
        s = active.s
        cycle = int(s // TWO_PI)
        self._last_cycle = cycle
        omega = 0.0 if active.paused else TWO_PI * active.spec.frequency
        return Setpoint(
            active.gait.theta(s),
            active.gait.theta_dot(s) * omega,
            s % TWO_PI,
            cycle,
            self._state(active),
            active.gait_id,
            active.spec,
        )

    @staticmethod
    def _state(active: _Active) -> GaitState:
        if active.paused:
            return GaitState.PAUSED
        cycles = active.s / TWO_PI
        ramp = active.gait.ramp_cycles
        end = active.gait.duration / TWO_PI
        if cycles < ramp:
            return GaitState.RAMP_IN
        if cycles >= end - ramp:
            return GaitState.RAMP_OUT
        return GaitState.RUNNING
