"""The gait values the gait generator, the steering controller and the ROS interface share:
a gait as described (GaitSpec), its state, a refusal, a servo lead, a modulation and one
setpoint. Pure."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from swimmer_model.gaits.families import (
    GAIT_FAMILIES,
    TWO_PI,
    AmplitudeRamp,
    Gait,
    HarmonicGait,
    ThreeLinkHarmonic,
    TravellingWave,
)
from swimmer_model.gaits.lead import LedGait, centers
from swimmer_model.gaits.modulated import HarmonicCoefficients

MODULATED_FAMILIES = ('harmonic_3link',)  # families the gait generator modulates per cycle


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
    """A gait that has crossed validation (config.gait.GaitConfig and its rules): the one gait
    value after that, for the schedule, the limit checks, steering and swimmer_msgs/Gait."""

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

    def coefficients(self) -> HarmonicCoefficients:
        """A 3-link harmonic gait's per-joint (amplitudes, phases, offsets), as
        ThreeLinkHarmonic evaluates them."""
        if self.family != 'harmonic_3link':
            raise GaitRefused(
                f'coefficients of 3-link harmonic gaits only, not {self.family}', 'family'
            )
        shape = ThreeLinkHarmonic(self.amplitude, self.phase, self.offset)
        arrays = (shape.amplitudes, shape.phases, shape.offsets)
        return HarmonicCoefficients(*(tuple(a.tolist()) for a in arrays))

    def ramped(self, n_joints: int) -> AmplitudeRamp:
        hold = self.cycles if self.cycles > 0 else None
        return AmplitudeRamp(self.shape(n_joints), self.ramp_cycles, hold)


@dataclass(frozen=True)
class Lead:
    """The servos' response the command cancels: per joint the lag [s] and the amplitude
    ratio (measured / commanded swing), as control.lag estimates them."""

    lag: tuple[float, ...]
    ratio: tuple[float, ...]

    def led(self, gait: Gait, frequency: float) -> LedGait:
        """The command for gait (unit angular frequency) at frequency [Hz]."""
        shift = TWO_PI * frequency * np.asarray(self.lag)
        return LedGait(gait, shift, 1.0 / np.asarray(self.ratio), centers(gait))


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


@dataclass(frozen=True)
class Modulation:
    """Parameters of a 3-link harmonic gait from `cycle` on (swimmer_msgs/GaitModulation)."""

    gait_id: str
    cycle: int
    amplitude: float  # [rad]
    phase: float  # [rad]
    offset: float  # [rad]
    stop: bool = False  # ramp out to the neutral shape from `cycle` instead
