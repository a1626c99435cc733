"""Gaits: periodic joint-angle paths theta(t) in the chain convention
(swimmer_model/doc/model.md "Gaits").

Every gait answers theta(t) and theta_dot(t) for t of any shape (result (*t.shape, N-1),
[rad] and [rad/s]) and knows its period [s], its number of joints and its duration
(infinite for a periodic gait). `AmplitudeRamp` wraps any gait with a ramp in, hold and ramp
out over whole cycles; it is itself a gait, so wrappers compose.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike

TWO_PI = 2.0 * math.pi


class GaitError(ValueError):
    """A gait description that cannot be followed."""


class Gait(ABC):
    """A joint-angle path: theta(t), theta_dot(t), period, n_joints, duration."""

    n_joints: int
    period: float

    @property
    def duration(self) -> float:
        """Time after which the gait rests at its final shape [s]; inf if it never ends."""
        return math.inf

    @property
    def is_periodic(self) -> bool:
        """True when theta(t + period) = theta(t) for all t (net motion per period exists)."""
        return True

    @abstractmethod
    def theta(self, t: ArrayLike) -> np.ndarray:
        """Joint angles at times t [s]: shape (*t.shape, n_joints) [rad]."""

    @abstractmethod
    def theta_dot(self, t: ArrayLike) -> np.ndarray:
        """Joint rates at times t [s]: shape (*t.shape, n_joints) [rad/s]."""

    def cycle(self, t: ArrayLike) -> np.ndarray:
        """Index of the cycle that time t [s] falls in (0 for the first period)."""
        return np.floor(np.asarray(t, dtype=float) / self.period).astype(int)

    def phase(self, t: ArrayLike) -> np.ndarray:
        """Fraction of the current cycle elapsed at time t [s], in [0, 1)."""
        return np.mod(np.asarray(t, dtype=float) / self.period, 1.0)


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0):
        raise GaitError(f'{name} must be a positive finite number, got {value!r}')
    return float(value)


def _finite_vector(name: str, values: ArrayLike) -> np.ndarray:
    array = np.array(values, dtype=float).reshape(-1)
    if array.size == 0 or not np.all(np.isfinite(array)):
        raise GaitError(f'{name} must be a non-empty list of finite numbers, got {values!r}')
    array.setflags(write=False)
    return array


def three_link_parameters(
    eps: ArrayLike, phi: ArrayLike, gamma: ArrayLike = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Harmonic (amplitudes, phases, offsets), each (..., 2), of 3-link gaits broadcast from
    (eps, phi, gamma) [rad]: theta_1,2 = gamma + eps*cos(omega*t -/+ phi/2)."""
    eps, phi, gamma = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (eps, phi, gamma)))
    return (
        np.stack([eps, eps], axis=-1),
        np.stack([-phi / 2.0, phi / 2.0], axis=-1),
        np.stack([gamma, gamma], axis=-1),
    )


def travelling_wave_parameters(
    n_joints: int, amplitude: ArrayLike, phi: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Harmonic (amplitudes, phases, offsets), each (..., n_joints), of travelling waves
    theta_k = A*sin(omega*t + k*phi) = A*cos(omega*t + k*phi - pi/2), k = 1..n_joints."""
    if not (isinstance(n_joints, (int, np.integer)) and n_joints >= 1):
        raise GaitError(f'n_joints must be a positive integer, got {n_joints!r}')
    amplitude, phi = np.broadcast_arrays(
        np.asarray(amplitude, dtype=float), np.asarray(phi, dtype=float)
    )
    k = np.arange(1, n_joints + 1)
    amplitudes = np.repeat(amplitude[..., None], n_joints, axis=-1)
    return amplitudes, phi[..., None] * k - math.pi / 2.0, np.zeros_like(amplitudes)


GAIT_FAMILIES = ('harmonic_3link', 'travelling_wave', 'harmonic')
"""The gait families, in the order of swimmer_msgs/Gait's FAMILY_* constants."""
TWO_PARAMETER_FAMILIES = GAIT_FAMILIES[:2]
"""Families of one amplitude and one phase: the 3-link gait (eps, phi), the wave (A, phi)."""


def family_parameters(
    family: str, n_joints: int, amplitude: ArrayLike, phi: ArrayLike, gamma: ArrayLike = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Harmonic (amplitudes, phases, offsets) of a family at broadcast (amplitude, phi) [rad];
    gamma is the 3-link offset (the wave has none)."""
    if family == 'harmonic_3link':
        if n_joints != 2:
            raise GaitError(f'the harmonic_3link family needs 2 joints, got {n_joints}')
        return three_link_parameters(amplitude, phi, gamma)
    if family == 'travelling_wave':
        if np.any(np.asarray(gamma) != 0.0):
            raise GaitError('the wave family has no offset')
        return travelling_wave_parameters(n_joints, amplitude, phi)
    raise GaitError(f'family must be one of {TWO_PARAMETER_FAMILIES}, got {family!r}')


class HarmonicGait(Gait):
    """theta_k(t) = offsets_k + amplitudes_k * cos(omega*t + phases_k) [rad], k = 1..N-1.

    omega is the angular frequency [rad/s]; omega = 1 gives the paper's t in [0, 2*pi).
    """

    def __init__(
        self,
        amplitudes: ArrayLike,
        phases: ArrayLike,
        offsets: ArrayLike | None = None,
        omega: float = 1.0,
    ) -> None:
        self.amplitudes = _finite_vector('amplitudes', amplitudes)
        self.phases = _finite_vector('phases', phases)
        self.offsets = (
            np.zeros_like(self.amplitudes)
            if offsets is None
            else _finite_vector('offsets', offsets)
        )
        if not (self.amplitudes.size == self.phases.size == self.offsets.size):
            raise GaitError(
                f'amplitudes, phases and offsets need one entry per joint, got '
                f'{self.amplitudes.size}, {self.phases.size}, {self.offsets.size}'
            )
        self.omega = _positive('omega', omega)
        self.n_joints = self.amplitudes.size
        self.period = TWO_PI / self.omega

    def _argument(self, t: ArrayLike) -> np.ndarray:
        return self.omega * np.asarray(t, dtype=float)[..., None] + self.phases

    def theta(self, t: ArrayLike) -> np.ndarray:
        return self.offsets + self.amplitudes * np.cos(self._argument(t))

    def theta_dot(self, t: ArrayLike) -> np.ndarray:
        return -self.omega * self.amplitudes * np.sin(self._argument(t))

    def __repr__(self) -> str:
        return (
            f'{type(self).__name__}(amplitudes={self.amplitudes.tolist()}, '
            f'phases={self.phases.tolist()}, offsets={self.offsets.tolist()}, '
            f'omega={self.omega})'
        )


class ThreeLinkHarmonic(HarmonicGait):
    """The paper's 3-link gait: theta_1,2 = gamma + eps*cos(omega*t -/+ phi/2) [rad]."""

    def __init__(self, eps: float, phi: float, gamma: float = 0.0, omega: float = 1.0) -> None:
        super().__init__(*three_link_parameters(eps, phi, gamma), omega)
        self.eps, self.phi, self.gamma = float(eps), float(phi), float(gamma)


class TravellingWave(HarmonicGait):
    """theta_k(t) = A*sin(omega*t + k*phi) [rad], k = 1..N-1
    (swimmer_model/doc/model.md N-link wave)."""

    def __init__(self, n_joints: int, amplitude: float, phi: float, omega: float = 1.0) -> None:
        super().__init__(*travelling_wave_parameters(n_joints, amplitude, phi), omega)
        self.amplitude, self.phi = float(amplitude), float(phi)


class AmplitudeRamp(Gait):
    """Ramp a gait in and out over whole cycles: theta = neutral + r(t) * (gait - neutral).

    r rises from 0 to 1 over `ramp_cycles` periods (raised cosine, so the joint rates are
    continuous), holds for `hold_cycles` periods (None: until `stopped_at`), then falls back
    to 0 over `ramp_cycles` periods. Before t = 0 and after the end the shape is `neutral`
    (default straight). Offsets ramp with the oscillation unless `neutral` equals them.
    """

    def __init__(
        self,
        gait: Gait,
        ramp_cycles: int,
        hold_cycles: int | None = None,
        neutral: ArrayLike | None = None,
    ) -> None:
        if not (isinstance(ramp_cycles, (int, np.integer)) and ramp_cycles >= 0):
            raise GaitError(f'ramp_cycles must be a non-negative integer, got {ramp_cycles!r}')
        if hold_cycles is not None and not (
            isinstance(hold_cycles, (int, np.integer)) and hold_cycles >= 0
        ):
            raise GaitError(
                f'hold_cycles must be a non-negative integer or None, got {hold_cycles!r}'
            )
        if not gait.is_periodic:
            raise GaitError('only a periodic gait can be ramped')
        self.gait = gait
        self.ramp_cycles = int(ramp_cycles)
        self.hold_cycles = None if hold_cycles is None else int(hold_cycles)
        self.neutral = (
            np.zeros(gait.n_joints) if neutral is None else _finite_vector('neutral', neutral)
        )
        if self.neutral.size != gait.n_joints:
            raise GaitError(f'neutral shape needs {gait.n_joints} angles, got {self.neutral.size}')
        self.n_joints = gait.n_joints
        self.period = gait.period

    @property
    def duration(self) -> float:
        if self.hold_cycles is None:
            return math.inf
        return (2 * self.ramp_cycles + self.hold_cycles) * self.period

    @property
    def is_periodic(self) -> bool:
        return False

    def stopped_at(self, t: float) -> AmplitudeRamp:
        """The same ramp, ramping out from the first whole cycle boundary at or after t [s]
        once the ramp in is complete."""
        hold = max(0, math.ceil(t / self.period - 1e-12) - self.ramp_cycles)
        return AmplitudeRamp(self.gait, self.ramp_cycles, hold, self.neutral)

    def _envelope_and_rate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.ramp_cycles == 0:
            inside = (t >= 0) & (t < self.duration)
            return inside.astype(float), np.zeros_like(t)
        ramp_time = self.ramp_cycles * self.period
        rising = np.clip(t / ramp_time, 0.0, 1.0)
        falling = np.clip((self.duration - t) / ramp_time, 0.0, 1.0)
        use_fall = falling < rising
        s = np.where(use_fall, falling, rising)
        ds_dt = np.where(use_fall, -1.0, 1.0) / ramp_time * ((s > 0.0) & (s < 1.0))
        return 0.5 * (1.0 - np.cos(math.pi * s)), 0.5 * math.pi * np.sin(math.pi * s) * ds_dt

    def envelope(self, t: ArrayLike) -> np.ndarray:
        """The amplitude factor r(t) in [0, 1]."""
        return self._envelope_and_rate(np.asarray(t, dtype=float))[0]

    def theta(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        r, _ = self._envelope_and_rate(t)
        return self.neutral + r[..., None] * (self.gait.theta(t) - self.neutral)

    def theta_dot(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        r, r_dot = self._envelope_and_rate(t)
        return r_dot[..., None] * (self.gait.theta(t) - self.neutral) + r[
            ..., None
        ] * self.gait.theta_dot(t)

    def __repr__(self) -> str:
        return (
            f'AmplitudeRamp({self.gait!r}, ramp_cycles={self.ramp_cycles}, '
            f'hold_cycles={self.hold_cycles})'
        )
