"""Servo calibration: joint angles [rad] to MULTI channel values and back.

A joint's channel value is `neutral + counts_per_rad * angle`, rounded; the sign of
`counts_per_rad` carries the servo's mounting sense. Angles are limited to the joint's
[lower, upper] interval, which must contain 0 rad (the neutral pose) and map inside the
+/-100 % channel range 204..1843.

YAML layout (swimmer_bringup/config/servos_*.yaml):

    servo_calibration:
      servo: Hitec HS-5685MH            # optional, informational
      joints:
        - {name: joint_1, channel: 0, neutral: 1024, counts_per_rad: 587.0,
           lower: -1.2, upper: 1.2, max_rate: 6.0}
      fit: {...}                        # optional: how a calibration run made this file

A file written by `swimmer_bringup.calibrate` also gives each joint what the mocap measured
of its servo: backlash [rad] (lost motion on a reversal), deadband [rad] and lag [s] (frame
sent to joint angle measured), all optional and 0 when absent.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from swimmer_driver.servo.multi import (
    CHANNEL_CENTER,
    CHANNEL_COUNT,
    CHANNEL_MAX,
    CHANNEL_MIN,
    CHANNEL_MINUS_100,
    CHANNEL_PLUS_100,
)
from swimmer_model.config.yaml_file import read_yaml

ROOT_KEY = 'servo_calibration'
_OPTIONAL_ROOT_KEYS = frozenset({'servo', 'fit'})
_JOINT_KEYS = ('name', 'channel', 'neutral', 'counts_per_rad', 'lower', 'upper', 'max_rate')
_MEASURED_KEYS = ('backlash', 'deadband', 'lag')
UNUSED_CHANNEL = CHANNEL_CENTER
"""Value sent on channels no joint uses."""


class CalibrationError(ValueError):
    """A calibration that is unreadable, incomplete or unsafe; the message names file and key."""


@dataclass(frozen=True)
class JointCalibration:
    """Mapping of one joint to its MULTI channel.

    channel: 0-based MULTI channel index; neutral: channel value at 0 rad;
    counts_per_rad: channel counts per radian, signed; lower, upper: angle limits [rad];
    max_rate: joint speed limit [rad/s]; backlash, deadband [rad], lag [s]: as measured.
    """

    name: str
    channel: int
    neutral: int
    counts_per_rad: float
    lower: float
    upper: float
    max_rate: float
    backlash: float = 0.0
    deadband: float = 0.0
    lag: float = 0.0

    def __post_init__(self) -> None:
        def fail(key: str, problem: str) -> None:
            raise CalibrationError(f'{self.name}.{key}: {problem}')

        if not self.name:
            fail('name', 'must not be empty')
        if not 0 <= self.channel < CHANNEL_COUNT:
            fail('channel', f'must be 0..{CHANNEL_COUNT - 1}, got {self.channel}')
        if not CHANNEL_MINUS_100 <= self.neutral <= CHANNEL_PLUS_100:
            fail('neutral', f'must be {CHANNEL_MINUS_100}..{CHANNEL_PLUS_100}, got {self.neutral}')
        if not math.isfinite(self.counts_per_rad) or self.counts_per_rad == 0:
            fail('counts_per_rad', f'must be finite and non-zero, got {self.counts_per_rad}')
        for key in ('lower', 'upper'):
            if not math.isfinite(getattr(self, key)):
                fail(key, f'must be finite, got {getattr(self, key)}')
        if not self.lower <= 0.0 <= self.upper or self.lower == self.upper:
            fail(
                'lower',
                f'need lower <= 0 <= upper and lower < upper, got lower '
                f'{self.lower}, upper {self.upper}',
            )
        if not math.isfinite(self.max_rate) or self.max_rate <= 0:
            fail('max_rate', f'must be finite and positive, got {self.max_rate}')
        for key in _MEASURED_KEYS:
            if not (math.isfinite(getattr(self, key)) and getattr(self, key) >= 0):
                fail(key, f'must be finite and >= 0, got {getattr(self, key)}')
        low, high = self.channel_range
        if low < CHANNEL_MINUS_100 or high > CHANNEL_PLUS_100:
            fail(
                'counts_per_rad',
                f'limits map to channel values {low}..{high}, outside '
                f'{CHANNEL_MINUS_100}..{CHANNEL_PLUS_100}',
            )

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


@dataclass(frozen=True)
class Calibration:
    """All joints of a robot, in chain order; `source` names where it was loaded from."""

    joints: tuple[JointCalibration, ...]
    source: str = '<memory>'

    def __post_init__(self) -> None:
        if not self.joints:
            raise CalibrationError(f'{self.source}: {ROOT_KEY}.joints: no joints')
        for attr in ('name', 'channel'):
            values = [getattr(j, attr) for j in self.joints]
            duplicates = sorted({v for v in values if values.count(v) > 1})
            if duplicates:
                raise CalibrationError(
                    f'{self.source}: {ROOT_KEY}.joints: duplicate {attr} {duplicates}'
                )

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


def _number(value: Any, where: str, *, integer: bool) -> int | float:
    kind = 'an integer' if integer else 'a number'
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CalibrationError(f'{where}: must be {kind}, got {value!r}')
    if integer and not isinstance(value, int):
        raise CalibrationError(f'{where}: must be {kind}, got {value!r}')
    return value if integer else float(value)


def _joint_from_mapping(item: Any, where: str) -> JointCalibration:
    if not isinstance(item, Mapping):
        raise CalibrationError(f'{where}: must be a mapping, got {item!r}')
    missing = [k for k in _JOINT_KEYS if k not in item]
    if missing:
        raise CalibrationError(f'{where}: missing key {missing[0]!r}')
    unknown = sorted(set(item) - set(_JOINT_KEYS) - set(_MEASURED_KEYS))
    if unknown:
        raise CalibrationError(f'{where}: unknown key {unknown[0]!r}')
    if not isinstance(item['name'], str):
        raise CalibrationError(f'{where}.name: must be a string, got {item["name"]!r}')
    return JointCalibration(
        name=item['name'],
        channel=_number(item['channel'], f'{where}.channel', integer=True),
        neutral=_number(item['neutral'], f'{where}.neutral', integer=True),
        counts_per_rad=_number(item['counts_per_rad'], f'{where}.counts_per_rad', integer=False),
        lower=_number(item['lower'], f'{where}.lower', integer=False),
        upper=_number(item['upper'], f'{where}.upper', integer=False),
        max_rate=_number(item['max_rate'], f'{where}.max_rate', integer=False),
        **{
            key: _number(item[key], f'{where}.{key}', integer=False)
            for key in _MEASURED_KEYS
            if key in item
        },
    )


def calibration_from_mapping(data: Any, source: str = '<memory>') -> Calibration:
    """Build a `Calibration` from parsed YAML; raises `CalibrationError` naming `source`."""
    if not isinstance(data, Mapping) or ROOT_KEY not in data:
        raise CalibrationError(f'{source}: missing key {ROOT_KEY!r}')
    root = data[ROOT_KEY]
    if not isinstance(root, Mapping):
        raise CalibrationError(f'{source}: {ROOT_KEY}: must be a mapping')
    unknown = sorted(set(root) - {'joints'} - _OPTIONAL_ROOT_KEYS)
    if unknown:
        raise CalibrationError(f'{source}: {ROOT_KEY}: unknown key {unknown[0]!r}')
    if 'joints' not in root:
        raise CalibrationError(f"{source}: {ROOT_KEY}: missing key 'joints'")
    items = root['joints']
    if not isinstance(items, list):
        raise CalibrationError(f'{source}: {ROOT_KEY}.joints: must be a list')
    joints = []
    for i, item in enumerate(items):
        where = f'{ROOT_KEY}.joints[{i}]'
        try:
            joints.append(_joint_from_mapping(item, where))
        except CalibrationError as exc:
            message = str(exc)
            prefix = '' if message.startswith(where) else f'{where}: '
            raise CalibrationError(f'{source}: {prefix}{message}') from None
    return Calibration(tuple(joints), source)


def load_calibration(path: str | Path) -> Calibration:
    """Read a servo calibration YAML file; any problem raises `CalibrationError`."""
    data, _ = read_yaml(path, CalibrationError)
    return calibration_from_mapping(data, str(path))
