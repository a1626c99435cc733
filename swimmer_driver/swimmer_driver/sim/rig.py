"""The simulated rig's truth: how the lab is really wired and what its servos really do.

The servo driver reads a calibration file (servos_*.yaml); the simulated hardware must not,
or a wrong file would be right by construction. The truth lives in the session's
`hardware.sim.rig` section instead:

    hardware:
      sim:
        rig:
          servos:                    # per joint: the servo that really moves it
            joint_1: {channel: 0, neutral: 1024.0, counts_per_rad: 587.0, sign: 1, backlash: 0.0}
            joint_2: {channel: 1, neutral: 1024.0, counts_per_rad: 587.0, sign: 1, backlash: 0.0}
          receiver: {rx_num: 0, telemetry: true}   # rx_num null: never bound (listening)
          motive_up_axis: y          # Motive's real up axis (default: the mocap file's)
          rigid_bodies: null         # what Motive really streams (default: the mocap file's)

A servo turns channel value c into the shaft angle sign * (c - neutral) / counts_per_rad
[rad] (neutral may be fractional: a real servo's centre is not a whole count); its gears
lose `backlash` [rad] of motion on every reversal: it is added to the gear play of the
pool's servo imperfections (hardware.sim.servos, sim/servos.py), which act on top of this
wiring (their offset and scale on the angle the rig's servo turns a channel into). A joint
missing from `servos` is wired exactly as the calibration file says, so a session without a
rig section runs a perfectly calibrated robot.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import Field

from swimmer_driver.servo.calibration import Calibration, JointCalibration
from swimmer_driver.servo.multi import CHANNEL_COUNT, CHANNEL_MAX, CHANNEL_MIN, RX_NUM_MASK
from swimmer_driver.sim.servos import ServoErrors
from swimmer_model.config.schema import Strict, declared


class RigServo(Strict):
    """One servo as it really is: its channel, centre [counts], scale [counts/rad] and
    mounting sign, and its gears' backlash [rad]."""

    channel: int = declared(description='0-based MULTI channel', ge=0, le=CHANNEL_COUNT - 1)
    neutral: float = declared(
        unit='counts', description='true value at 0 rad', ge=CHANNEL_MIN, le=CHANNEL_MAX
    )
    counts_per_rad: float = declared(unit='counts/rad', description='true scale', gt=0.0)
    sign: Literal[-1, 1] = Field(1, description='mounting sense')
    backlash: float = declared(0.0, 'rad', 'lost motion on a reversal', ge=0.0, le=0.5)

    def to_angle(self, value: int) -> float:
        """Shaft angle [rad] for channel `value`."""
        return self.sign * (value - self.neutral) / self.counts_per_rad


class RigReceiver(Strict):
    """The DSM receiver: the module RX number it is bound to (None: never bound, listening
    for a bind), and whether the module reports telemetry on its serial line."""

    rx_num: int | None = declared(
        0, '', 'module RX number bound to, null = never bound', ge=0, le=RX_NUM_MASK
    )
    telemetry: bool = Field(True, description='the module reports telemetry')


class RigBody(Strict):
    """A rigid body Motive really streams."""

    link: int = declared(description='0-based link index along the chain', ge=0)
    name: str = Field(min_length=1)
    id: int = declared(description='Motive streaming id', ge=0)


class RigSettings(Strict):
    """session.hardware.sim.rig: the truth the simulated hardware runs on."""

    servos: dict[str, RigServo] = Field({}, description='per joint name: its real servo')
    receiver: RigReceiver = Field(default_factory=RigReceiver)
    motive_up_axis: Literal['y', 'z'] | None = Field(
        None, description="Motive's real up axis, null = the mocap file's"
    )
    rigid_bodies: list[RigBody] | None = Field(
        None, description="what Motive really streams, null = the mocap file's"
    )

    def wiring_problem(self, calibration: Calibration) -> tuple[str, str, str] | None:
        """Why the rig cannot drive the calibration's joints, as (key under rig, problem,
        allowed), or None if it can."""
        unknown = sorted(set(self.servos) - set(calibration.names))
        if unknown:
            return (
                f'servos.{unknown[0]}',
                'is not a joint of the servo calibration',
                'joints ' + ', '.join(calibration.names),
            )
        channels = [self.servo_of(joint).channel for joint in calibration.joints]
        repeated = sorted({c for c in channels if channels.count(c) > 1})
        if repeated:
            return 'servos', f'two joints on channel {repeated[0]}: {channels}', 'one per channel'
        return None

    def servo_of(self, joint: JointCalibration) -> RigServo:
        """The servo that really moves `joint`: the rig's, or one wired exactly as the
        calibration says."""
        return self.servos.get(joint.name) or RigServo(
            channel=joint.channel,
            neutral=float(joint.neutral),
            counts_per_rad=abs(joint.counts_per_rad),
            sign=1 if joint.counts_per_rad > 0 else -1,
        )


class RigWiring:
    """Channels to shaft angles through the rig's real servos, in joint (chain) order."""

    def __init__(self, rig: RigSettings, calibration: Calibration) -> None:
        problem = rig.wiring_problem(calibration)
        if problem is not None:  # the session loaders refuse this first, with file and line
            raise ValueError('rig.{}: {}; allowed: {}'.format(*problem))
        self.names = calibration.names
        self.servos = tuple(rig.servo_of(joint) for joint in calibration.joints)

    def channels_to_angles(self, channels: Sequence[int]) -> np.ndarray:
        """Shaft angles [rad] the servos take for the 16 channel values."""
        if len(channels) != CHANNEL_COUNT:
            raise ValueError(f'need {CHANNEL_COUNT} channels, got {len(channels)}')
        return np.array([servo.to_angle(channels[servo.channel]) for servo in self.servos])

    @property
    def backlash(self) -> np.ndarray:
        """Each servo's gear play [rad], in joint order."""
        return np.array([servo.backlash for servo in self.servos])

    def with_backlash(self, errors: ServoErrors) -> ServoErrors:
        """The pool's servo imperfections with the rig's gear play added to theirs: one
        play model (the servo bank's) for both."""
        total = np.add(errors.backlash, self.backlash)
        return dataclasses.replace(errors, backlash=tuple(float(b) for b in total))
