"""Whether a gait, led or not, and the steering modulations of a 3-link gait stay within a
robot's joint and rate limits, checked on the shapes exactly as they would be commanded.
Pure."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from swimmer_model.config.robot import RobotConfig
from swimmer_model.gaits.families import AmplitudeRamp, Gait
from swimmer_model.gaits.modulated import ModulatedHarmonic
from swimmer_model.gaits.values import (
    MODULATED_FAMILIES,
    TWO_PI,
    GaitRefused,
    GaitSpec,
    Lead,
)

CHECK_SAMPLES_PER_CYCLE = 256  # samples per cycle when checking a gait against the limits
STEERING_OFFSET_MARGIN = 0.01  # [rad] kept between amplitude + offset and a joint limit


def check_feasible(spec: GaitSpec, robot: RobotConfig, lead: Lead | None = None) -> AmplitudeRamp:
    """The ramped gait if the robot's joint and rate limits allow it (as led, with a
    lead), else GaitRefused."""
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
    check_limits(sample, s, spec.frequency, robot, spec.family)
    if lead is not None:
        check_limits(lead.led(sample, spec.frequency), s, spec.frequency, robot, spec.family)
    return gait


def check_limits(gait: Gait, s: np.ndarray, frequency: float, robot: RobotConfig, family: str):
    """GaitRefused unless the gait (at unit angular frequency, sampled at phases s [rad]) stays
    within every joint's angle limits and, at `frequency` [Hz], its rate limit."""
    theta = gait.theta(s)
    rate = np.abs(gait.theta_dot(s)) * TWO_PI * frequency
    for j, name in enumerate(robot.joint_names):
        low, high = theta[:, j].min(), theta[:, j].max()
        if low < robot.lower[j] or high > robot.upper[j]:
            raise GaitRefused(
                f'{name} would reach [{low:.3f}, {high:.3f}] rad, beyond its limits',
                'amplitudes' if family == 'harmonic' else 'amplitude',
                f'{name} within [{robot.lower[j]:.3f}, {robot.upper[j]:.3f}] rad '
                '(amplitude and offset together)',
            )
        if rate[:, j].max() > robot.max_rate[j]:
            raise GaitRefused(
                f'{name} would move at {rate[:, j].max():.2f} rad/s, beyond its rate limit',
                'frequency',
                f'a peak rate 2 pi f amplitude of {name} <= {robot.max_rate[j]:.2f} rad/s',
            )


def check_steering(
    spec: GaitSpec, robot: RobotConfig, max_offset: float, approach_amplitude: float = 0.0
) -> None:
    """GaitRefused unless every modulation a steering controller may send for this 3-link gait
    (offset within +-max_offset [rad], phase of either sign, the gait's amplitude or the
    approach amplitude [rad] when > 0, any change from one cycle to the next, blended over a
    cycle) keeps within the joint and rate limits."""
    if spec.family not in MODULATED_FAMILIES:
        raise GaitRefused(
            f'steering modulates {", ".join(MODULATED_FAMILIES)} gaits, not {spec.family}',
            'family',
            ', '.join(MODULATED_FAMILIES),
        )
    amplitudes = (
        (spec.amplitude, approach_amplitude) if approach_amplitude > 0 else (spec.amplitude,)
    )
    extremes = [spec] + [
        replace(spec, amplitude=amplitude, offset=offset, phase=direction * spec.phase)
        for amplitude in amplitudes
        for offset in (-max_offset, max_offset)
        for direction in (1, -1)
    ]
    s = np.linspace(TWO_PI, 2 * TWO_PI, CHECK_SAMPLES_PER_CYCLE, endpoint=False)
    for old in extremes:
        for new in extremes:
            shape = ModulatedHarmonic(old.coefficients(), 1.0)
            shape.set_cycle(1, new.coefficients())
            check_limits(shape, s, spec.frequency, robot, spec.family)


def steering_offset(
    spec: GaitSpec, robot: RobotConfig, max_offset: float, approach_amplitude: float = 0.0
) -> float:
    """The offset range [rad] a steering controller may use for this 3-link gait: max_offset,
    less what the joint limits leave beside the amplitude. GaitRefused (key `amplitude`,
    `approach_amplitude` or `frequency`) when no offset is left, when the approach amplitude is
    not below the gait's, or when a modulation would break the limits (check_steering)."""
    room = min(min(robot.upper) - spec.amplitude, -max(robot.lower) - spec.amplitude)
    offset = min(max_offset, room - STEERING_OFFSET_MARGIN)
    if offset <= 0.0:
        raise GaitRefused(
            f'{spec.amplitude:g} rad leaves no offset within the joint limits to steer with',
            'amplitude',
            f'< {room:g} rad',
        )
    if approach_amplitude >= spec.amplitude:
        raise GaitRefused(
            f'{approach_amplitude:g} rad is not below the gait amplitude {spec.amplitude:g} rad',
            'approach_amplitude',
            f'0 (off) or < {spec.amplitude:g} rad',
        )
    try:
        check_steering(spec, robot, offset, approach_amplitude)
    except GaitRefused as error:
        if error.key == 'family':
            raise
        raise GaitRefused(
            f'steering (offsets to +-{offset:.3f} rad, reversals): {error}',
            'frequency',
            'a lower frequency or amplitude',
        ) from None
    return offset
