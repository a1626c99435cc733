"""A harmonic gait whose parameters change at cycle boundaries, smoothly.

The steering controller modulates the running gait once per cycle: the offset for
curvature, the sign of the phase for direction, the amplitude for speed. A step in any of
them would step the joint angles, so each change is blended over the cycle that follows
its boundary with a raised cosine b(s) = (1 - cos(pi s)) / 2, s the fraction of the cycle:
theta and theta_dot stay continuous (b' = 0 at both ends), and the cycle after the blend
is exactly the new gait. Frequency is fixed (the perfect-fluid motion per cycle does not
depend on it); phases are blended as angles, so a phase reversal passes through the
reciprocal (no-motion) shape mid-cycle.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.gaits.families import Gait, GaitError

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class HarmonicCoefficients:
    """A harmonic gait's per-joint coefficients, evaluated (not a gait's description, which
    is a GaitSpec): theta_k = offsets_k + amplitudes_k * cos(omega t + phases_k) [rad]."""

    amplitudes: tuple[float, ...]
    phases: tuple[float, ...]
    offsets: tuple[float, ...]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(
            np.asarray(x, dtype=float) for x in (self.amplitudes, self.phases, self.offsets)
        )


def _blend(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raised-cosine weight b(s) and db/ds for s in [0, 1]."""
    return 0.5 * (1.0 - np.cos(math.pi * s)), 0.5 * math.pi * np.sin(math.pi * s)


class ModulatedHarmonic(Gait):
    """A harmonic gait at angular frequency omega [rad/s] whose parameters for each cycle are
    set with `set_cycle(k, params)`; cycle k blends from cycle k-1's parameters to its own.

    Cycles with no parameters of their own keep the last ones set; cycle 0 starts from
    `initial`. Time t = 0 is the start of cycle 0.
    """

    def __init__(self, initial: HarmonicCoefficients, omega: float) -> None:
        if not (math.isfinite(omega) and omega > 0.0):
            raise GaitError(f'omega must be positive, got {omega}')
        self.omega = float(omega)
        self.period = TWO_PI / self.omega
        self.n_joints = len(initial.amplitudes)
        self._cycles: list[int] = [-1]
        self._params: list[HarmonicCoefficients] = [self._checked(initial)]
        self._stacked: list[np.ndarray] = [np.stack(initial.arrays())]  # (3, N) per entry

    def _checked(self, params: HarmonicCoefficients) -> HarmonicCoefficients:
        arrays = params.arrays()
        if any(a.shape != (self.n_joints,) or not np.all(np.isfinite(a)) for a in arrays):
            raise GaitError(f'gait parameters must be {self.n_joints} finite values each')
        return params

    def set_cycle(self, cycle: int, params: HarmonicCoefficients) -> None:
        """Parameters for cycle `cycle` onwards; only the last cycle set or a later one."""
        if cycle < self._cycles[-1]:
            raise GaitError(f'cycle {cycle} is before the last one set ({self._cycles[-1]})')
        params = self._checked(params)
        if cycle == self._cycles[-1]:
            self._params[-1] = params
            self._stacked[-1] = np.stack(params.arrays())
        else:
            self._cycles.append(int(cycle))
            self._params.append(params)
            self._stacked.append(np.stack(params.arrays()))

    def _index(self, cycle: int) -> int:
        return max(bisect.bisect_right(self._cycles, cycle) - 1, 0)

    def params(self, cycle: int) -> HarmonicCoefficients:
        """The parameters cycle `cycle` ends with."""
        return self._params[self._index(cycle)]

    def _at(self, t: ArrayLike) -> tuple[np.ndarray, ...]:
        """Start and end parameters (3, ..., N) of each time's cycle, the blend b and db/dt."""
        t = np.asarray(t, dtype=float)
        cycle = np.floor(t / self.period).astype(int)
        s = t / self.period - cycle
        new = np.empty((3, *t.shape, self.n_joints))
        old = np.empty_like(new)
        for k in np.unique(cycle).tolist():
            mask = cycle == k
            new[:, mask] = self._stacked[self._index(k)][:, None, :]
            old[:, mask] = self._stacked[self._index(k - 1)][:, None, :]
        b, db = _blend(s)
        return old, new, b[..., None], db[..., None] / self.period, t[..., None]

    def _scalar(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Blended (amp, phase, offset) (3, N) at one time t [s] and their rates: the
        simulated pool samples one instant at a time, so this path avoids the masks."""
        cycle = math.floor(t / self.period)
        s = t / self.period - cycle
        old = self._stacked[self._index(cycle - 1)]
        new = self._stacked[self._index(cycle)]
        b = 0.5 * (1.0 - math.cos(math.pi * s))
        db = 0.5 * math.pi * math.sin(math.pi * s) / self.period
        return old + b * (new - old), db * (new - old)

    def theta(self, t: ArrayLike) -> np.ndarray:
        if np.ndim(t) == 0:
            (amp, ph, off), _ = self._scalar(float(t))
            return off + amp * np.cos(self.omega * float(t) + ph)
        old, new, b, _, t = self._at(t)
        amp, ph, off = old + b * (new - old)
        return off + amp * np.cos(self.omega * t + ph)

    def theta_dot(self, t: ArrayLike) -> np.ndarray:
        if np.ndim(t) == 0:
            (amp, ph, off), (d_amp, d_ph, d_off) = self._scalar(float(t))
            arg = self.omega * float(t) + ph
            return d_off + d_amp * np.cos(arg) - amp * np.sin(arg) * (self.omega + d_ph)
        old, new, b, db, t = self._at(t)
        amp, ph, off = old + b * (new - old)
        d_amp, d_ph, d_off = db * (new - old)
        arg = self.omega * t + ph
        return d_off + d_amp * np.cos(arg) - amp * np.sin(arg) * (self.omega + d_ph)
