"""The simulated pool's settings (a session's `hardware.sim:` section), declared once.

`SimConfig` is what the session check validates and what the simulated hardware runs with;
`SimSessionView` is the part of a session file the simulated hardware reads by itself (the
files, hardware.sim and the gait; the session check has validated the rest). The pool's
size lives here too: the default start pose is its centre. Pure.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationInfo, model_validator

from swimmer_driver.natnet.server import DEFAULT_RATE_HZ, MAX_RATE_HZ
from swimmer_driver.natnet.version import SUPPORTED_VERSIONS
from swimmer_driver.sim.markers import DEFAULT_OCCLUSION_DURATION
from swimmer_driver.sim.rig import RigSettings
from swimmer_model.config.gait import GaitConfig
from swimmer_model.config.schema import Strict, declared, refuse

POOL_LENGTH = 4.01
"""Inner length of the pool along its x axis [m]."""
POOL_WIDTH = 1.51
"""Inner width of the pool along its y axis [m]."""
DEFAULT_POOL_DELTA = 0.05
"""Added-mass factor that fits the floating prototypes (swimmer_model/doc/model.md)."""
NATNET_VERSIONS = tuple(f'{v[0]}.{v[1]}' for v in SUPPORTED_VERSIONS)  # as written: '4.1'


def _version_as_written(value: object) -> object:
    """4.1 unquoted (a YAML number) is the version '4.1'."""
    return f'{value:.1f}' if isinstance(value, float) else value


NatNetVersion = Annotated[Literal[NATNET_VERSIONS], BeforeValidator(_version_as_written)]
"""A NatNet version as a configuration file writes it: '4.1' (or 4.1), one this stack speaks."""


class SimConfig(Strict):
    """hardware.sim: the simulated water, Motive and start pose."""

    pool_delta: float = declared(
        DEFAULT_POOL_DELTA, '', "added-mass factor of the pool's water", gt=0.0, le=1.0
    )
    natnet_version: NatNetVersion = Field('4.1', description='NatNet bitstream')
    mocap_rate: float = declared(DEFAULT_RATE_HZ, 'Hz', 'mocap frame rate', gt=0.0, le=MAX_RATE_HZ)
    marker_noise: float = declared(0.0, 'm', 'standard deviation per marker coordinate', ge=0.0)
    occlusion_rate: float = declared(0.0, '', 'fraction of link-frames untracked', ge=0.0, lt=1.0)
    occlusion_duration: float = declared(
        DEFAULT_OCCLUSION_DURATION, 's', 'mean length of an occlusion', gt=0.0
    )
    drop_rate: float = declared(0.0, '', 'fraction of frames never sent', ge=0.0, lt=1.0)
    drag: float = declared(0.0, '1/s', 'unmodelled linear drag, 0 = perfect fluid', ge=0.0)
    current: list[float] = Field(
        [0.0, 0.0], min_length=2, max_length=2, description='water current (vx, vy) [m/s]'
    )
    start_pose: list[float] = Field(
        [POOL_LENGTH / 2.0, POOL_WIDTH / 2.0, 0.0],
        min_length=3,
        max_length=3,
        description='base link (x, y, beta) in the pool frame [m, m, rad]',
    )
    seed: int = declared(0, '', 'of the noise, occlusions and drops', ge=0)
    rig: RigSettings = Field(
        default_factory=RigSettings, description="the rig's truth: wiring, servos, receiver"
    )

    @model_validator(mode='after')
    def _wired(self, info: ValidationInfo) -> SimConfig:
        """With the servo calibration in the context (`calibration`), the rig must be able
        to drive its joints."""
        calibration = (info.context or {}).get('calibration')
        problem = self.rig.wiring_problem(calibration) if calibration is not None else None
        if problem is not None:
            key, what, allowed = problem
            raise refuse(f'rig.{key}', what, allowed)
        return self


class _Lenient(BaseModel):
    model_config = ConfigDict(extra='ignore', strict=True, frozen=True)


class _SimHardware(_Lenient):
    sim: SimConfig = Field(default_factory=SimConfig)


class _SimSession(_Lenient):
    robot: str = Field(min_length=1)
    servos: str = Field(min_length=1)
    mocap: str = Field(min_length=1)
    hardware: _SimHardware = Field(default_factory=_SimHardware)
    gait: GaitConfig


class SimSessionView(_Lenient):
    """What the simulated hardware reads of a session file."""

    session: _SimSession
