"""The simulated hardware's configuration, declared once: its pool settings and its own file.

`SimConfig` is the pool's settings (a session's `hardware.sim:` section, which the session
check validates); `SimHardwareFile` is the file the simulated hardware runs from, resolved by
whoever starts it (the session runner writes it into the run directory):

    sim_hardware:
      robot: /abs/robot.yaml   # the robot, the servo calibration and the mocap mapping
      servos: /abs/servos.yaml
      mocap: /abs/mocap.yaml
      settings:                # SimConfig
        preset: lab            # perfect (the model's own pool, the default) or lab
        drag: {enabled: false} # any key given here overrides the preset's value
      gait: {...}              # GaitConfig, for --gait-standalone
      serial_tcp_port: null    # the servo port on 127.0.0.1:PORT (0: any), null: a pty
      natnet_port: 0           # NatNet command port on 127.0.0.1 (0: any)

`perfect` is the pool the model predicts with: every effect off. `lab` turns every effect on
at the magnitudes estimated for the paper's prototypes (swimmer_driver/doc/pool.md derives
each number). A preset is a mapping of the same keys; the section's own keys are merged over
it, group by group, so `hardware.sim.walls.friction=0` changes one number of the lab.
sim/settings.py turns a SimConfig into the components' settings.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field, ValidationInfo, model_validator

from swimmer_driver.natnet.server import DEFAULT_RATE_HZ, MAX_RATE_HZ
from swimmer_driver.natnet.version import SUPPORTED_VERSIONS
from swimmer_driver.sim.markers import DEFAULT_FLIP_DURATION, DEFAULT_OCCLUSION_DURATION
from swimmer_driver.sim.pool import DEFAULT_POOL_DELTA, DEFAULT_STEP
from swimmer_driver.sim.rig import RigSettings
from swimmer_model.config.gait import GaitConfig
from swimmer_model.config.pool_geometry import LAB_POOL
from swimmer_model.config.schema import Strict, declared, refuse
from swimmer_model.physics.drag import NORMAL_DRAG_COEFFICIENT, TANGENTIAL_DRAG_COEFFICIENT

NATNET_VERSIONS = tuple(f'{v[0]}.{v[1]}' for v in SUPPORTED_VERSIONS)  # as written: '4.1'
PRESETS: dict[str, dict[str, Any]] = {
    'perfect': {},
    'lab': {
        'marker_noise': 0.0003,
        'occlusion_rate': 0.01,
        'occlusion_duration': 0.05,
        'drop_rate': 0.005,
        'flip_rate': 0.001,
        'flip_duration': 0.2,
        'latency_jitter': 0.001,
        'drag': {'enabled': True},
        'immersion': {'enabled': True},
        'walls': {'enabled': True},
        'servos': {'enabled': True},
        'step': 0.01,
    },
}
"""The named pools: keys of SimConfig over its defaults (swimmer_driver/doc/pool.md)."""


class DragEffect(Strict):
    """Per-link resistive drag on the links' velocity through the water."""

    enabled: bool = False
    normal_cd: float = declared(NORMAL_DRAG_COEFFICIENT, '', 'broadside drag coefficient', ge=0.0)
    tangential_cd: float = declared(
        TANGENTIAL_DRAG_COEFFICIENT, '', 'drag coefficient along the link', ge=0.0
    )
    viscous: bool = Field(True, description='the Stokes layer under the links (linear drag)')
    frequency: float = declared(0.25, 'Hz', 'where the Stokes layer is evaluated', gt=0.0)
    scale: float = declared(1.0, '', 'factor on every drag coefficient', ge=0.0)


class ImmersionEffect(Strict):
    """Floating links: the masses that set each link's draft d = m / (rho pi a b); with
    `enabled` each link has its own draft and (depth_scaled_delta) an added-mass factor
    delta * d_k / mean(d). Drag uses the drafts either way (the mean one if not enabled)."""

    enabled: bool = False
    link_mass: float = declared(0.07, 'kg', 'each link with its servo', gt=0.0)
    base_extra_mass: float = declared(0.08, 'kg', 'battery and receiver on the base link', ge=0.0)
    depth_scaled_delta: bool = Field(True, description="each link's delta scales with its draft")


class WallEffect(Strict):
    """Rigid pool walls and the Coulomb friction of a link sliding along one."""

    enabled: bool = False
    friction: float = declared(0.3, '', 'Coulomb coefficient along a wall', ge=0.0)


class ServoEffect(Strict):
    """Servo imperfections, per servo: offsets and scales (drawn with the seed from their
    standard deviations unless listed), backlash and the speed limit under load."""

    enabled: bool = False
    offset_std: float = declared(0.03, 'rad', 'calibration offset, standard deviation', ge=0.0)
    scale_std: float = declared(0.04, '', 'calibration scale error, standard deviation', ge=0.0)
    offsets: list[float] | None = Field(None, description='per-servo offsets [rad]')
    scales: list[float] | None = Field(None, description='per-servo scales (1 = exact)')
    backlash: float = declared(0.01, 'rad', 'total gear play', ge=0.0)
    max_rate: float | None = declared(
        5.2, 'rad/s', 'speed limit under load (null: no-load)', gt=0.0
    )


def _version_as_written(value: object) -> object:
    """4.1 unquoted (a YAML number) is the version '4.1'."""
    return f'{value:.1f}' if isinstance(value, float) else value


NatNetVersion = Annotated[Literal[NATNET_VERSIONS], BeforeValidator(_version_as_written)]
"""A NatNet version as a configuration file writes it: '4.1' (or 4.1), one this stack speaks."""


class SimConfig(Strict):
    """hardware.sim: the preset, the simulated water, Motive, the start pose and the effects."""

    preset: Literal[tuple(PRESETS)] = Field('perfect', description='perfect or lab')
    pool_delta: float = declared(
        DEFAULT_POOL_DELTA, '', "added-mass factor of the pool's water", gt=0.0, le=1.0
    )
    natnet_version: NatNetVersion = Field('4.1', description='NatNet bitstream')

    @model_validator(mode='before')
    @classmethod
    def _over_the_preset(cls, data: Any) -> Any:
        """The named preset's keys under the section's own (mappings merged key by key)."""
        if not isinstance(data, Mapping):
            return data
        preset = data.get('preset', 'perfect')
        if preset not in PRESETS:
            raise refuse('preset', f'unknown preset {preset!r}', ', '.join(PRESETS))
        return _merged(PRESETS[preset], data)

    mocap_rate: float = declared(DEFAULT_RATE_HZ, 'Hz', 'mocap frame rate', gt=0.0, le=MAX_RATE_HZ)
    marker_noise: float = declared(0.0, 'm', 'standard deviation per marker coordinate', ge=0.0)
    occlusion_rate: float = declared(0.0, '', 'fraction of link-frames untracked', ge=0.0, lt=1.0)
    occlusion_duration: float = declared(
        DEFAULT_OCCLUSION_DURATION, 's', 'mean length of an occlusion', gt=0.0
    )
    drop_rate: float = declared(0.0, '', 'fraction of frames never sent', ge=0.0, lt=1.0)
    flip_rate: float = declared(
        0.0, '', 'fraction of link-frames streamed turned by pi', ge=0.0, lt=1.0
    )
    flip_duration: float = declared(DEFAULT_FLIP_DURATION, 's', 'length of a flip', gt=0.0)
    latency_jitter: float = declared(
        0.0, 's', "scale of the half-normal extra delay of a frame's sending", ge=0.0
    )
    current: list[float] = Field(
        [0.0, 0.0], min_length=2, max_length=2, description='water current (vx, vy) [m/s]'
    )
    start_pose: list[float] = Field(
        [*LAB_POOL.centre, 0.0],
        min_length=3,
        max_length=3,
        description='base link (x, y, beta) in the pool frame [m, m, rad]',
    )
    seed: int = declared(0, '', 'of every random draw of the pool, servos and Motive', ge=0)
    step: float = declared(
        DEFAULT_STEP, 's', "longest step of the pool's integration", gt=0.0, le=0.01
    )
    drag: DragEffect = Field(default_factory=DragEffect)
    immersion: ImmersionEffect = Field(default_factory=ImmersionEffect)
    walls: WallEffect = Field(default_factory=WallEffect)
    servos: ServoEffect = Field(default_factory=ServoEffect)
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


def _merged(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """base with override merged over it, mappings key by key (neither is changed)."""
    result = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(result.get(key), Mapping):
            result[key] = _merged(result[key], value)
        else:
            result[key] = copy.deepcopy(value)
    return result


class SimHardwareSection(Strict):
    """sim_hardware: everything the simulated hardware runs with, resolved (absolute paths)."""

    robot: str = Field(min_length=1, description='robot YAML (absolute path)')
    servos: str = Field(
        min_length=1, description="servo calibration YAML (absolute path): the driver's view"
    )
    mocap: str = Field(min_length=1, description='mocap YAML (absolute path)')
    settings: SimConfig = Field(default_factory=SimConfig)
    gait: GaitConfig | None = Field(None, description='the gait of --gait-standalone')
    serial_tcp_port: int | None = declared(
        None, '', 'servo port on 127.0.0.1 (0: any free port), null: a pty', ge=0, le=65535
    )
    natnet_port: int = declared(
        0, '', 'NatNet command port on 127.0.0.1 (0: any free port)', ge=0, le=65535
    )


class SimHardwareFile(Strict):
    """The simulated hardware's file."""

    sim_hardware: SimHardwareSection
