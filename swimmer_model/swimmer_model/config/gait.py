"""The gait: one schema and one set of rules for the session file's `gait:` section, the
gait generator's parameters and its set_gait requests, so each is refused in the same words.

Rules beyond the types and ranges (checked by `GaitContext`, which knows the robot, the servos
and the setpoint stream): amplitude and offset within the joint limits (the tighter of the
robot's and the servos'), the peak joint rate within the rate limit, the frequency at most
1/MIN_SETPOINTS_PER_CYCLE of the setpoint rate (no aliasing) and BANDWIDTH_FRACTION of the
servos' bandwidth; ramps of at least one cycle (a ramp of 0 would step the joints from the
neutral pose to the gait's start angles in one setpoint). Pure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import ValidationInfo, model_validator

from swimmer_model.config.gait_limits import check_feasible
from swimmer_model.config.robot import MAX_JOINT_ANGLE, RobotConfig, tighter_limits
from swimmer_model.config.schema import (
    ConfigError,
    Loc,
    Problem,
    Strict,
    declared,
    key_path,
    refuse,
    validate,
)
from swimmer_model.gaits.families import GAIT_FAMILIES
from swimmer_model.gaits.values import GaitRefused, GaitSpec

MAX_FREQUENCY = 5.0  # [Hz]
MIN_SETPOINTS_PER_CYCLE = 10  # setpoints per gait cycle: fewer and the stream aliases the gait
BANDWIDTH_FRACTION = 0.5  # highest gait frequency as a fraction of the servos' bandwidth
MAX_RAMP_CYCLES = 20
MAX_CYCLES = 1_000_000
PER_JOINT = ('amplitudes', 'phases', 'offsets')


class GaitConfig(Strict):
    """A gait as the session file, the parameters and swimmer_msgs/Gait describe it: the
    input, validated by these rules; what passes is used as its GaitSpec (`spec`)."""

    family: Literal[GAIT_FAMILIES] = declared(description='gait family', dynamic=True)
    amplitude: float = declared(0.0, 'rad', 'eps or A', ge=0.0, le=MAX_JOINT_ANGLE, dynamic=True)
    frequency: float = declared(
        0.25, 'Hz', 'gait frequency', gt=0.0, le=MAX_FREQUENCY, dynamic=True
    )
    phase: float = declared(0.0, 'rad', 'phi', ge=-2 * math.pi, le=2 * math.pi, dynamic=True)
    offset: float = declared(
        0.0,
        'rad',
        'gamma, the 3-link offset',
        ge=-MAX_JOINT_ANGLE,
        le=MAX_JOINT_ANGLE,
        dynamic=True,
    )
    amplitudes: list[float] = declared([], 'rad', 'per-joint amplitudes (harmonic)', dynamic=True)
    phases: list[float] = declared([], 'rad', 'per-joint phases (harmonic)', dynamic=True)
    offsets: list[float] = declared([], 'rad', 'per-joint offsets (harmonic)', dynamic=True)
    ramp_cycles: int = declared(
        1, 'cycles', 'whole cycles to ramp in and out', ge=1, le=MAX_RAMP_CYCLES, dynamic=True
    )
    cycles: int = declared(
        0, 'cycles', 'at full amplitude, 0 = until stopped', ge=0, le=MAX_CYCLES, dynamic=True
    )

    @model_validator(mode='after')
    def _rules(self, info: ValidationInfo) -> GaitConfig:
        if self.family == 'harmonic':
            if not self.amplitudes or len(self.phases) != len(self.amplitudes):
                raise refuse(
                    'phases' if self.amplitudes else 'amplitudes',
                    f'{len(self.amplitudes)} amplitudes and {len(self.phases)} phases',
                    'one amplitude and one phase per joint',
                )
            if self.offsets and len(self.offsets) != len(self.amplitudes):
                raise refuse('offsets', f'{len(self.offsets)} offsets', 'none or one per joint')
        else:
            for key in PER_JOINT:
                if getattr(self, key):
                    raise refuse(
                        key, f'is set for family {self.family}', 'the harmonic family only'
                    )
        if self.family == 'travelling_wave' and self.offset != 0.0:
            raise refuse('offset', 'the travelling wave has no offset', '0')
        context = (info.context or {}).get('gait')
        if context is not None:
            context.check(self)
        return self

    def spec(self) -> GaitSpec:
        """The validated gait's value, as the schedule, steering and the messages use it."""
        values = self.model_dump()
        return GaitSpec(**{k: tuple(v) if k in PER_JOINT else v for k, v in values.items()})


@dataclass(frozen=True)
class GaitContext:
    """What a gait is checked against: the robot with the joint limits in force, the setpoint
    rate [Hz] and the servos' bandwidth [Hz] (None: not known)."""

    robot: RobotConfig
    setpoint_rate: float
    servo_bandwidth: float | None = None

    def check(self, gait: GaitConfig) -> None:
        """Raise the broken rule (frequency against the streams, then limits and rates)."""
        f, rate = gait.frequency, self.setpoint_rate
        if f > rate / MIN_SETPOINTS_PER_CYCLE:
            raise refuse(
                'frequency',
                f'{f:g} Hz leaves {rate / f:.1f} setpoints per cycle at {rate:g} Hz (aliasing)',
                f'<= {rate / MIN_SETPOINTS_PER_CYCLE:g} Hz, the setpoint rate / '
                f'{MIN_SETPOINTS_PER_CYCLE}',
            )
        bandwidth = self.servo_bandwidth
        if bandwidth is not None and f > BANDWIDTH_FRACTION * bandwidth:
            raise refuse(
                'frequency',
                f'{f:g} Hz is beyond what the servos follow (bandwidth {bandwidth:g} Hz)',
                f'<= {BANDWIDTH_FRACTION * bandwidth:g} Hz, {BANDWIDTH_FRACTION:g} x the '
                'servo bandwidth',
            )
        try:
            check_feasible(gait.spec(), self.robot)
        except GaitRefused as error:
            raise refuse(error.key, str(error), error.allowed) from None


LIMIT_PARAMETERS = ('lower', 'upper', 'max_rate')
PLACEHOLDER = [0.0]  # ROS's stand-in for an empty list parameter: "none given"


def parameter_limits(robot: RobotConfig, values: Mapping[str, Sequence[float]]) -> RobotConfig:
    """The robot with its joint limits narrowed by a node's lower, upper and max_rate
    parameters (PLACEHOLDER or empty: the robot's own); ValueError when a list has not one
    value per joint."""
    limits = {}
    for key in LIMIT_PARAMETERS:
        given = [float(v) for v in values[key]]
        limits[key] = [] if given == PLACEHOLDER else given
        if limits[key] and len(given) != robot.swimmer.n_joints:
            raise ValueError(f'{key}: {len(given)} values for {robot.swimmer.n_joints} joints')
    return tighter_limits(robot, **limits)


def refusal(error: GaitRefused, source: str, prefix: Loc = ('gait',)) -> ConfigError:
    """A GaitRefused of the running schedule as the one-line error the session file gets."""
    key = key_path((*prefix, error.key)) if error.key else key_path(prefix)
    return ConfigError([Problem(source, None, key, str(error), error.allowed)])


def check_gait(
    data: Mapping[str, Any],
    context: GaitContext,
    source: str,
    lines: Mapping[Loc, int] | None = None,
    prefix: Loc = ('gait',),
) -> GaitSpec:
    """data (a raw gait mapping) checked as a gait for context: its GaitSpec, or ConfigError
    in the words the session file gets."""
    return validate(
        GaitConfig, data, source, lines, context={'gait': context}, prefix=prefix
    ).spec()
