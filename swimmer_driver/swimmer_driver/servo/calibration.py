"""Servo calibration: joint angles [rad] to MULTI channel values and back.

A joint's channel value is `neutral + counts_per_rad * angle`, rounded; the sign of
`counts_per_rad` carries the servo's mounting sense. Angles are limited to the joint's
[lower, upper] interval, which must contain 0 rad (the neutral pose) and map inside the
+/-100 % channel range 204..1843.

YAML layout (swimmer_bringup/config/servos_*.yaml):

    servo_calibration:
      servo: Hitec HS-5685MH            # optional, informational
      bandwidth: 4.0                    # [Hz], optional: gaits must stay below half of it
      joints:
        - {name: joint_1, channel: 0, neutral: 1024, counts_per_rad: 587.0,
           lower: -1.2, upper: 1.2, max_rate: 6.0}
      fit: {previous: FILE, date: ..., uncertainty: {joint_1: {neutral: 0.4, ...}}}
                                        # optional: how a calibration run made this file

A file written by `swimmer_bringup.calibrate` also gives each joint what the mocap measured
of its servo: backlash [rad] (lost motion on a reversal), deadband [rad] and lag [s] (frame
sent to joint angle measured), all optional and 0 when absent.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from pydantic import Field, model_validator

from swimmer_driver.servo.multi import (
    CHANNEL_CENTER,
    CHANNEL_COUNT,
    CHANNEL_MAX,
    CHANNEL_MIN,
    CHANNEL_MINUS_100,
    CHANNEL_PLUS_100,
)
from swimmer_model.config.robot import MAX_JOINT_ANGLE
from swimmer_model.config.schema import Strict, declared, refuse, validate
from swimmer_model.config.yaml_file import load_model

ROOT_KEY = 'servo_calibration'
UNUSED_CHANNEL = CHANNEL_CENTER
"""Value sent on channels no joint uses."""
DEFAULT_BANDWIDTH = 4.0
"""[Hz] a hobby servo's small-signal bandwidth when the file states none (measure yours)."""


class JointCalibration(Strict):
    """Mapping of one joint to its MULTI channel.

    channel: 0-based MULTI channel index; neutral: channel value at 0 rad;
    counts_per_rad: channel counts per radian, signed; lower, upper: angle limits [rad];
    max_rate: joint speed limit [rad/s]; backlash, deadband [rad], lag [s]: as measured.
    """

    name: str = Field(min_length=1)
    channel: int = declared(description='0-based MULTI channel', ge=0, le=CHANNEL_COUNT - 1)
    neutral: int = declared(
        unit='counts', description='value at 0 rad', ge=CHANNEL_MINUS_100, le=CHANNEL_PLUS_100
    )
    counts_per_rad: float = declared(unit='counts/rad', description='signed', ge=-1e4, le=1e4)
    lower: float = declared(unit='rad', ge=-MAX_JOINT_ANGLE, le=0.0)
    upper: float = declared(unit='rad', ge=0.0, le=MAX_JOINT_ANGLE)
    max_rate: float = declared(unit='rad/s', gt=0.0, le=100.0)
    backlash: float = declared(0.0, 'rad', 'measured lost motion on a reversal', ge=0.0, le=0.5)
    deadband: float = declared(0.0, 'rad', 'measured smallest move followed', ge=0.0, le=0.5)
    lag: float = declared(0.0, 's', 'measured, frame sent to joint angle', ge=0.0, le=1.0)

    @model_validator(mode='after')
    def _safe(self) -> JointCalibration:
        if self.counts_per_rad == 0:
            raise refuse('counts_per_rad', 'is 0', 'a non-zero number in [-10000, 10000]')
        if self.lower >= self.upper:
            raise refuse('upper', f'{self.upper:g} is not above lower {self.lower:g}', '> lower')
        low, high = self.channel_range
        if low < CHANNEL_MINUS_100 or high > CHANNEL_PLUS_100:
            raise refuse(
                'counts_per_rad',
                f'the limits map to channel values {low}..{high}',
                f'limits inside {CHANNEL_MINUS_100}..{CHANNEL_PLUS_100}',
            )
        return self

    @property
    def channel_range(self) -> tuple[int, int]:
        """Inclusive channel values of the angle limits, low first."""
        ends = sorted((self._raw_channel(self.lower), self._raw_channel(self.upper)))
        return ends[0], ends[1]

    def _raw_channel(self, angle: float) -> int:
        return round(self.neutral + self.counts_per_rad * angle)

    def clamp(self, angle: float) -> tuple[float, bool]:
        """`angle` [rad] limited to [lower, upper], and whether it had to be."""
        if math.isnan(angle):
            raise ValueError(f'{self.name}: angle is NaN')
        limited = min(max(angle, self.lower), self.upper)
        return limited, limited != angle

    def to_channel(self, angle: float) -> tuple[int, bool]:
        """Channel value for `angle` [rad], clamped into the limits, and whether it was."""
        limited, clamped = self.clamp(angle)
        return self._raw_channel(limited), clamped

    def to_angle(self, value: int) -> float:
        """Angle [rad] a servo takes for channel `value` (not limited: a servo obeys the wire)."""
        if not CHANNEL_MIN <= value <= CHANNEL_MAX:
            raise ValueError(
                f'{self.name}: channel value {value} outside {CHANNEL_MIN}..{CHANNEL_MAX}'
            )
        return (value - self.neutral) / self.counts_per_rad


class ChannelCommand(NamedTuple):
    """The 16 channel values for a pose and which joints were clamped to reach them."""

    channels: tuple[int, ...]
    clamped: tuple[bool, ...]


class JointFit(Strict):
    """fit.uncertainty.<joint>: the standard uncertainties of one joint's fitted values and
    the staircase residual (RMS); null where the run could not estimate one."""

    neutral: float | None = declared(None, 'counts', ge=0.0)
    counts_per_rad: float | None = declared(None, 'counts/rad', ge=0.0)
    backlash: float | None = declared(None, 'rad', ge=0.0)
    deadband: float | None = declared(None, 'rad', ge=0.0)
    lag: float | None = declared(None, 's', ge=0.0)
    residual: float | None = declared(None, 'rad', ge=0.0)


class CalibrationRun(Strict):
    """fit: how `swimmer_bringup.calibrate` made this file (informational, not used)."""

    previous: str = Field(min_length=1, description='the calibration file the run started from')
    date: str = Field(min_length=1, description='when, ISO 8601 local time')
    uncertainty: dict[str, JointFit] = Field({}, description='per joint name')


class ServoSection(Strict):
    """servo_calibration: the servo model, its bandwidth, the joints in chain order and, for a
    measured file, the calibration run that made it."""

    servo: str = ''
    bandwidth: float = declared(
        DEFAULT_BANDWIDTH, unit='Hz', description='small-signal bandwidth', gt=0.0, le=100.0
    )
    joints: list[JointCalibration] = Field(min_length=1)
    fit: CalibrationRun | None = None

    @model_validator(mode='after')
    def _unique(self) -> ServoSection:
        for attr in ('name', 'channel'):
            values = [getattr(j, attr) for j in self.joints]
            repeated = sorted({v for v in values if values.count(v) > 1})
            if repeated:
                raise refuse('joints', f'{attr} {repeated[0]!r} appears twice', f'unique {attr}s')
        names = [j.name for j in self.joints]
        for name in self.fit.uncertainty if self.fit is not None else ():
            if name not in names:
                raise refuse(
                    f'fit.uncertainty.{name}', 'is not a joint', 'joints ' + ', '.join(names)
                )
        return self


class ServoFile(Strict):
    """A servo calibration YAML file."""

    servo_calibration: ServoSection


@dataclass(frozen=True)
class Calibration:
    """All joints of a robot, in chain order; `source` names where it was loaded from,
    `servo` the servo model the file names."""

    joints: tuple[JointCalibration, ...]
    source: str = '<memory>'
    bandwidth: float = DEFAULT_BANDWIDTH  # [Hz]
    servo: str = ''

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def lower(self) -> np.ndarray:
        """Lower angle limits [rad]."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """Upper angle limits [rad]."""
        return np.array([j.upper for j in self.joints])

    @property
    def max_rate(self) -> np.ndarray:
        """Joint speed limits [rad/s]."""
        return np.array([j.max_rate for j in self.joints])

    def _check_length(self, values: Sequence[Any], what: str) -> None:
        if len(values) != len(self.joints):
            raise ValueError(f'need {len(self.joints)} {what}, got {len(values)}')

    def angles_to_channels(self, angles: Sequence[float]) -> ChannelCommand:
        """All 16 channels for joint `angles` [rad]; unused channels get `UNUSED_CHANNEL`."""
        self._check_length(angles, 'angles')
        channels = [UNUSED_CHANNEL] * CHANNEL_COUNT
        clamped = []
        for joint, angle in zip(self.joints, angles, strict=True):
            channels[joint.channel], was_clamped = joint.to_channel(float(angle))
            clamped.append(was_clamped)
        return ChannelCommand(tuple(channels), tuple(clamped))

    def channels_to_angles(self, channels: Sequence[int]) -> np.ndarray:
        """Joint angles [rad] the servos take for the 16 channel values."""
        if len(channels) != CHANNEL_COUNT:
            raise ValueError(f'need {CHANNEL_COUNT} channels, got {len(channels)}')
        return np.array([j.to_angle(channels[j.channel]) for j in self.joints])

    def neutral_channels(self) -> tuple[int, ...]:
        """The 16 channels of the neutral pose (every joint at 0 rad)."""
        return self.angles_to_channels([0.0] * len(self.joints)).channels

    def channel_limits(self) -> tuple[tuple[int, int], ...]:
        """Inclusive (low, high) per channel for `multi.encode_frame`; unused: full range."""
        limits = [(CHANNEL_MIN, CHANNEL_MAX)] * CHANNEL_COUNT
        for joint in self.joints:
            limits[joint.channel] = joint.channel_range
        return tuple(limits)


def calibration_from_mapping(data: Any, source: str = '<memory>') -> Calibration:
    """Build a `Calibration` from parsed YAML; ConfigError naming `source` and the key."""
    return _calibration(validate(ServoFile, data, source).servo_calibration, source)


def load_calibration(path: str | Path) -> Calibration:
    """Read a servo calibration YAML file; any problem raises ConfigError."""
    document, _ = load_model(path, ServoFile, what='a servo calibration YAML file')
    return _calibration(document.servo_calibration, str(path))


def _calibration(section: ServoSection, source: str) -> Calibration:
    return Calibration(tuple(section.joints), source, section.bandwidth, section.servo)
