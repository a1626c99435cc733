"""Servo lag from the mocap, and the lead that cancels it.

At the gait's frequency a servo's response is, to first order, a delay and a gain: the
measured joint angle follows ratio * command(t - lag). Projecting commanded and measured
angles over whole cycles onto (1, cos wt, sin wt) gives each joint's complex amplitude; their
quotient is ratio * exp(-i w lag). The gait generator then leads the command: phases
advanced by w * lag, oscillation amplitudes divided by the ratio, so the measured angles
track the intended gait in time. A lead the servos cannot follow (the led gait beyond the
joints' rate or angle limits) is refused with a reason, not distorted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.gaits.modulated import HarmonicCoefficients

LEARNING_RATE = 0.3  # weight of the newest window in the running estimate
MIN_RATIO = 0.5  # a joint answering with less than half the commanded swing is a fault


class LeadRefused(ValueError):
    """A lead that would drive a joint beyond its limits."""


@dataclass(frozen=True)
class Response:
    """Per joint: measured/commanded oscillation amplitude, and the lag [s]."""

    ratio: np.ndarray
    lag: np.ndarray


def harmonic_response(
    t: ArrayLike, commanded: ArrayLike, measured: ArrayLike, omega: float
) -> Response:
    """The response at angular frequency omega [rad/s] from samples over whole cycles:
    times (K,) [s], commanded and measured angles (K, J) [rad]."""
    t = np.asarray(t, dtype=float)
    basis = np.stack([np.ones_like(t), np.cos(omega * t), np.sin(omega * t)], axis=1)
    coef_c, *_ = np.linalg.lstsq(basis, np.asarray(commanded, dtype=float), rcond=None)
    coef_m, *_ = np.linalg.lstsq(basis, np.asarray(measured, dtype=float), rcond=None)
    # a*cos + b*sin = Re((a - i b) e^{i w t}): complex amplitude a - i b
    quotient = (coef_m[1] - 1j * coef_m[2]) / (coef_c[1] - 1j * coef_c[2])
    lag = np.mod(-np.angle(quotient), 2.0 * math.pi) / omega
    lag = np.where(lag > math.pi / omega, lag - 2.0 * math.pi / omega, lag)  # nearest: +-T/2
    return Response(np.abs(quotient), lag)


@dataclass
class LagEstimator:
    """Running estimate of each joint's response, one window (whole cycles) at a time."""

    ratio: np.ndarray | None = None
    lag: np.ndarray | None = None
    windows: int = 0

    def update(self, response: Response) -> Response:
        """Fold in a window's response; return the running estimate."""
        if np.any(response.ratio < MIN_RATIO) or not np.all(np.isfinite(response.lag)):
            raise ValueError(
                f'joint response out of range: ratio {response.ratio}, lag {response.lag}'
            )
        if self.ratio is None:
            self.ratio, self.lag = response.ratio.copy(), response.lag.copy()
        else:
            self.ratio = self.ratio + LEARNING_RATE * (response.ratio - self.ratio)
            self.lag = self.lag + LEARNING_RATE * (response.lag - self.lag)
        self.windows += 1
        return Response(self.ratio.copy(), self.lag.copy())


def lead(
    params: HarmonicCoefficients,
    omega: float,
    response: Response,
    lower: ArrayLike,
    upper: ArrayLike,
    max_rate: ArrayLike,
) -> HarmonicCoefficients:
    """The command whose servo response is the gait `params` at omega [rad/s]: phases
    advanced by omega * lag, amplitudes divided by the ratio; LeadRefused if that command
    leaves the joint limits [rad] or rates [rad/s]."""
    amps, phases, offsets = params.arrays()
    led_amps = amps / response.ratio
    led_phases = phases + omega * response.lag
    reach_low, reach_high = offsets - led_amps, offsets + led_amps
    rate = led_amps * omega
    for j in range(amps.size):
        if reach_low[j] < np.asarray(lower)[j] or reach_high[j] > np.asarray(upper)[j]:
            raise LeadRefused(
                f'joint {j + 1}: the led command would reach [{reach_low[j]:.3f}, '
                f'{reach_high[j]:.3f}] rad, beyond its limits'
            )
        if rate[j] > np.asarray(max_rate)[j]:
            raise LeadRefused(
                f'joint {j + 1}: the led command would move at {rate[j]:.2f} rad/s, beyond '
                f'{np.asarray(max_rate)[j]:.2f} rad/s: the servos cannot follow this gait'
            )
    return HarmonicCoefficients(
        tuple(led_amps.tolist()), tuple(led_phases.tolist()), params.offsets
    )


MIN_FILL = 0.8  # of a cycle's expected mocap samples, for its window to count


@dataclass
class CycleResponses:
    """Commanded and measured joint angles, and the servos' response over each whole cycle
    of running gait: the gait generator feeds its setpoints (command) and the mocap's raw
    joint angles (measure); at each cycle boundary it gets the running estimate."""

    rate: float = 100.0  # [Hz] nominal mocap rate
    estimator: LagEstimator = field(default_factory=LagEstimator)
    rejected: int = 0  # windows too sparse or with a response out of range
    _commanded: list[tuple[float, np.ndarray]] = field(default_factory=list)
    _measured: list[tuple[float, np.ndarray]] = field(default_factory=list)
    _open: tuple[str, int, float, float, bool] | None = None  # gait, cycle, start, f, running

    def measure(self, t: float, angles: ArrayLike) -> None:
        angles = np.asarray(angles, dtype=float)
        if np.all(np.isfinite(angles)):
            self._measured.append((t, angles))

    def command(
        self, t: float, angles: ArrayLike, gait_id: str, cycle: int, running: bool, f: float
    ) -> Response | None:
        """One setpoint at time t [s]; the running estimate when it closes a whole running
        cycle of the same gait, else None."""
        self._commanded.append((t, np.asarray(angles, dtype=float)))
        previous = self._open
        if previous is not None and previous[:2] == (gait_id, cycle):
            if not running:
                self._open = (*previous[:4], False)
            return None
        self._open = (gait_id, cycle, t, f, running)
        if previous is None or not previous[4] or previous[0] != gait_id or f != previous[3]:
            return None
        estimate = self._window(previous[2], t, 2.0 * math.pi * previous[3])
        self._commanded = [c for c in self._commanded if c[0] >= t - 1.0]
        self._measured = [m for m in self._measured if m[0] >= t]
        return estimate

    def _window(self, start: float, end: float, omega: float) -> Response | None:
        measured = [m for m in self._measured if start <= m[0] < end]
        if len(measured) < MIN_FILL * (end - start) * self.rate or len(self._commanded) < 2:
            self.rejected += 1
            return None
        t = np.array([m[0] for m in measured])
        times = np.array([c[0] for c in self._commanded])
        values = np.array([c[1] for c in self._commanded])
        commanded = np.stack(
            [np.interp(t, times, values[:, j]) for j in range(values.shape[1])], axis=1
        )
        try:
            return self.estimator.update(
                harmonic_response(t, commanded, np.array([m[1] for m in measured]), omega)
            )
        except ValueError:
            self.rejected += 1
            return None
