"""Servo calibration from the joint angles the mocap measures: the motion plan and the fit.

Each servo is driven alone through channel values on a plan built from the current
calibration (`CalibrationPlan`): a staircase about its neutral, up to +amplitude, down to
-amplitude and back (levels held until the joint settles), a few one-count steps at the top
of the stairs, and a slow sine. All of it stays within `fraction` of the joint's limits and
moves at `rate` [rad/s] at most.

The fit (`fit_servo`) takes what was sent (channel value over time) and what was measured
(joint angles over time), and gives, with standard uncertainties:
- the joint the channel really moves (the one that moved most);
- neutral [counts] and counts_per_rad (signed), from the settled staircase levels by least
  squares on  theta = (c - neutral) / counts_per_rad -/+ backlash/2,  the sign of the last
  term following the direction of approach;
- backlash [rad]: the lost motion on a reversal. The servo's own deadband (it stops within
  deadband of its command) adds twice itself to it: from the joint angle alone the two
  cannot be told apart, so this is their sum;
- deadband [rad]: the smallest command step, continuing in the direction of approach,
  that moves the joint (the one-count steps: below one count means within the resolution);
- lag [s]: the delay from a frame leaving the PC to the joint angle reaching it, from the
  sine by least squares over delays.
A fit whose staircase residual exceeds `max_residual` is refused (`FitRefused`). Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swimmer_driver.servo.calibration import JointCalibration

LAG_GRID = np.arange(0.0, 0.4, 0.002)
"""Delays tried for the lag fit [s]."""


class FitRefused(ValueError):
    """A fit that must not be used; the message is one line saying why and what to do."""


@dataclass(frozen=True)
class CalibrationPlan:
    """How one servo is moved: fraction of its limits, speed [rad/s], staircase steps per
    side, hold per level [s], settled window [s], one-count steps, sine period [s] and
    cycles, and the largest staircase residual accepted [rad]."""

    fraction: float = 0.5
    rate: float = 0.5
    steps: int = 4
    hold: float = 0.6
    settle_window: float = 0.2
    micro_steps: int = 3
    sine_period: float = 4.0
    sine_cycles: float = 1.5
    max_residual: float = 0.01

    def __post_init__(self) -> None:
        if not 0 < self.fraction <= 0.8:
            raise ValueError(f'fraction must be in (0, 0.8], got {self.fraction}')
        if not self.settle_window < self.hold:
            raise ValueError('settle_window must be shorter than hold')

    def levels(self, joint: JointCalibration) -> np.ndarray:
        """The staircase's channel values, in order: 0 .. +S .. -S .. 0 steps of A/S."""
        s = self.steps
        index = np.concatenate(
            [np.arange(0, s + 1), np.arange(s - 1, -s - 1, -1), np.arange(-s + 1, 1)]
        )
        reach = self.amplitude_counts(joint) - self.micro_steps  # room for the one-count steps
        return joint.neutral + index * reach / s

    def amplitude_counts(self, joint: JointCalibration) -> float:
        """The staircase's reach [counts] from neutral: `fraction` of the nearer limit."""
        return self.fraction * min(-joint.lower, joint.upper) * abs(joint.counts_per_rad)


@dataclass(frozen=True)
class Segment:
    """A piece of the plan: kind ('level', 'micro', 'sine'), start, end [s], and for a level
    or a micro step its channel value and direction of approach (+1 up, -1 down, 0 none)."""

    kind: str
    start: float
    end: float
    value: float = 0.0
    direction: int = 0


class ServoProfile:
    """The channel value of one servo's plan over time, and its segments."""

    def __init__(self, plan: CalibrationPlan, joint: JointCalibration) -> None:
        self.plan = plan
        self.joint = joint
        counts_rate = plan.rate * abs(joint.counts_per_rad)  # [counts/s]
        knots_t, knots_c = [0.0], [float(joint.neutral)]
        segments: list[Segment] = []
        t, c = 0.0, float(joint.neutral)

        def go(value: float, hold: float, kind: str) -> None:
            nonlocal t, c
            direction = int(np.sign(value - c))
            t += abs(value - c) / counts_rate
            knots_t.append(t)
            knots_c.append(value)
            segments.append(Segment(kind, t, t + hold, value, direction))
            t += hold
            knots_t.append(t)
            knots_c.append(value)
            c = value

        levels = plan.levels(joint)
        top = plan.steps
        for i, level in enumerate(levels):
            go(float(round(level)), plan.hold, 'level')
            if i == top:
                for _ in range(plan.micro_steps):
                    go(c + 1.0, plan.hold, 'micro')
        self.staircase_end = t
        self._knots = (np.array(knots_t), np.array(knots_c))
        self.segments = segments
        amplitude = 0.8 * plan.amplitude_counts(joint)
        # the sine starts at neutral going up: c = n + A sin(w (t - t0)), never faster than
        # the plan's rate
        self.sine_start = t
        self.sine_amplitude = amplitude
        self.sine_period = max(plan.sine_period, 2 * math.pi * amplitude / counts_rate)
        self.duration = t + self.sine_period * plan.sine_cycles
        segments.append(Segment('sine', t, self.duration))

    def __call__(self, t: float) -> float:
        """Channel value (unrounded) at `t` seconds into the plan."""
        if t < self.sine_start:
            return float(np.interp(t, *self._knots))
        phase = 2 * math.pi * (min(t, self.duration) - self.sine_start) / self.sine_period
        return self.joint.neutral + self.sine_amplitude * math.sin(phase)


@dataclass(frozen=True)
class ServoFit:
    """A fitted servo: the joint its channel moves, neutral [counts], counts_per_rad
    (signed), backlash, deadband [rad], lag [s], each with a standard uncertainty, and the
    staircase residual (RMS) [rad]."""

    joint: int
    channel: int
    neutral: float
    neutral_sd: float
    counts_per_rad: float
    counts_per_rad_sd: float
    backlash: float
    backlash_sd: float
    deadband: float
    deadband_sd: float
    lag: float
    lag_sd: float
    residual: float


def _window_mean(times: np.ndarray, values: np.ndarray, start: float, end: float) -> float:
    mask = (times >= start) & (times <= end)
    return float(values[mask].mean()) if mask.any() else math.nan


def fit_servo(
    profile: ServoProfile,
    channel: int,
    origin: float,
    sent: np.ndarray,
    times: np.ndarray,
    angles: np.ndarray,
) -> ServoFit:
    """Fit one servo. `origin` [s]: when the plan started; `sent` (K, 2): send times [s] and
    channel values of the frames; `times` (M,), `angles` (M, J): the measured joint angles."""
    plan = profile.plan
    if len(times) < 10:
        raise FitRefused(f'channel {channel}: too few mocap frames ({len(times)}) to fit')
    rel = times - origin
    stair = rel < profile.staircase_end
    reach = np.ptp(angles[stair], axis=0)
    joint = int(np.argmax(reach))
    expected = plan.amplitude_counts(profile.joint) / abs(profile.joint.counts_per_rad)
    if reach[joint] < 0.25 * expected:
        raise FitRefused(
            f'channel {channel} moved no joint (largest swing {reach[joint]:.3f} rad for about '
            f'{2 * expected:.2f}); bind the receiver and check the servo power'
        )
    theta = angles[:, joint]
    window = plan.settle_window

    levels = [s for s in profile.segments if s.kind == 'level' and s.direction != 0]
    rows, measured = [], []
    for seg in levels:
        value = _window_mean(rel, theta, seg.end - window, seg.end)
        if math.isfinite(value):
            rows.append((seg.value, 1.0, float(seg.direction)))
            measured.append(value)
    if len(rows) < 5:
        raise FitRefused(f'channel {channel}: the mocap lost the joint on the staircase')
    x, y = np.array(rows), np.array(measured)
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    resid = y - x @ coef
    dof = max(len(y) - 3, 1)
    sigma2 = float(resid @ resid) / dof
    cov = sigma2 * np.linalg.inv(x.T @ x)
    residual = float(np.sqrt(np.mean(resid**2)))
    a, b, g = (float(v) for v in coef)
    if residual > plan.max_residual:
        raise FitRefused(
            f'channel {channel}: the staircase fit leaves {residual:.4f} rad RMS '
            f'(> {plan.max_residual:g}); the joint is not a linear servo here (binding, '
            'loose link or mocap trouble): check it and calibrate again'
        )
    counts = 1.0 / a
    neutral = -b / a
    grad_n = np.array([b / a**2, -1.0 / a, 0.0])
    backlash = -2.0 * g * math.copysign(1.0, a)

    deadband, deadband_sd = _deadband(profile, rel, theta, counts, window)
    lag, lag_sd = _lag(profile, origin, sent, times, theta)
    return ServoFit(
        joint=joint,
        channel=int(channel),
        neutral=neutral,
        neutral_sd=float(math.sqrt(max(grad_n @ cov @ grad_n, 0.0))),
        counts_per_rad=counts,
        counts_per_rad_sd=float(math.sqrt(cov[0, 0]) / a**2),
        backlash=backlash,
        backlash_sd=float(2.0 * math.sqrt(cov[2, 2])),
        deadband=deadband,
        deadband_sd=deadband_sd,
        lag=lag,
        lag_sd=lag_sd,
        residual=residual,
    )


def _deadband(
    profile: ServoProfile, rel: np.ndarray, theta: np.ndarray, counts: float, window: float
) -> tuple[float, float]:
    """The command change [rad] the one-count steps needed before the joint moved on."""
    top = [s for s in profile.segments if s.kind == 'level'][profile.plan.steps]
    micro = [s for s in profile.segments if s.kind == 'micro']
    step = 1.0 / abs(counts)  # one count [rad]
    if not micro:
        return math.nan, math.nan
    previous = _window_mean(rel, theta, top.end - window, top.end)
    pushed = 0.0
    for seg in micro:
        pushed += step
        value = _window_mean(rel, theta, seg.end - window, seg.end)
        if abs(value - previous) >= 0.5 * step:
            return max(pushed - step, 0.0), step
    return pushed, step


def _lag(
    profile: ServoProfile, origin: float, sent: np.ndarray, times: np.ndarray, theta: np.ndarray
) -> tuple[float, float]:
    """Delay [s] that best explains the sine by theta = a c(t - L) + b + g sign(dc/dt)."""
    start = origin + profile.sine_start + 0.25 * profile.sine_period
    end = origin + profile.duration
    mask = (times >= start) & (times <= end)
    t, y = times[mask], theta[mask]
    if len(t) < 20 or len(sent) < 2:
        return math.nan, math.nan
    sent_t, sent_c = sent[:, 0], sent[:, 1]
    rates = np.gradient(sent_c, sent_t)
    costs, fits = [], []
    for lag in LAG_GRID:
        c = np.interp(t - lag, sent_t, sent_c)
        d = np.sign(np.interp(t - lag, sent_t, rates))
        x = np.column_stack([c, np.ones_like(c), d])
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        resid = y - x @ coef
        costs.append(float(resid @ resid))
        fits.append(coef)
    k = int(np.argmin(costs))
    lag = float(LAG_GRID[k])
    if 0 < k < len(LAG_GRID) - 1:  # a parabola through the three best
        c0, c1, c2 = costs[k - 1], costs[k], costs[k + 1]
        curvature = c0 - 2 * c1 + c2
        if curvature > 0:
            lag += 0.5 * (c0 - c2) / curvature * (LAG_GRID[1] - LAG_GRID[0])
    a = fits[k][0]
    slope = a * np.interp(t - lag, sent_t, rates)  # d theta / d lag = -a dc/dt
    sigma2 = costs[k] / max(len(t) - 4, 1)
    information = float(slope @ slope)
    lag_sd = math.sqrt(sigma2 / information) if information > 0 else math.nan
    return lag, lag_sd
