"""session.hardware.sim: the simulated pool lab's settings, its presets and its effects.

    hardware:
      sim:
        preset: lab            # perfect (the model's own pool, the default) or lab
        drag: {enabled: false} # any key given here overrides the preset's value
        ...

`perfect` is the pool the model predicts with: every effect off. `lab` turns every effect on
at the magnitudes estimated for the paper's prototypes (doc/pool.md derives each number).
A preset is a mapping of the same keys; the session's own keys are merged over it, group by
group, so `hardware.sim.walls.friction=0` changes one number of the lab. Lengths in metres,
angles in radians, times in seconds, masses in kilograms.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from swimmer_driver.natnet.server import DEFAULT_RATE_HZ, MAX_RATE_HZ
from swimmer_driver.natnet.version import SUPPORTED_VERSIONS, Version
from swimmer_driver.sim.markers import DEFAULT_FLIP_DURATION, DEFAULT_OCCLUSION_DURATION
from swimmer_driver.sim.pool import DEFAULT_POOL_DELTA, DEFAULT_STEP, PoolSettings
from swimmer_driver.sim.servos import ServoErrors
from swimmer_model.physics.drag import (
    NORMAL_DRAG_COEFFICIENT,
    TANGENTIAL_DRAG_COEFFICIENT,
    WATER_KINEMATIC_VISCOSITY,
    DragCoefficients,
    LinkResistance,
)
from swimmer_model.physics.geometry import Swimmer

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
"""The named pools: keys of SimSettings over its defaults (doc/pool.md, 'Presets')."""


class SimConfigError(ValueError):
    """A session that the simulated hardware cannot run; the message names file and key."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra='forbid', frozen=True)


class DragEffect(_Strict):
    """Per-link resistive drag: drag coefficients (normal, tangential), the viscous Stokes
    layer (on or off) at `frequency` [Hz], and `scale`, a factor on every coefficient."""

    enabled: bool = False
    normal_cd: float = Field(NORMAL_DRAG_COEFFICIENT, ge=0.0)
    tangential_cd: float = Field(TANGENTIAL_DRAG_COEFFICIENT, ge=0.0)
    viscous: bool = True
    frequency: float = Field(0.25, gt=0.0)
    scale: float = Field(1.0, ge=0.0)


class ImmersionEffect(_Strict):
    """Floating links: each link's mass (with its servo) and the extra mass on the base link
    (battery, receiver) set its draft, d = m / (rho pi a b); with `enabled` each link has its
    own draft and (depth_scaled_delta) an added-mass factor delta * d_k / mean(d). Drag uses
    the drafts whether or not this is enabled (the mean draft on every link if not)."""

    enabled: bool = False
    link_mass: float = Field(0.07, gt=0.0)
    base_extra_mass: float = Field(0.08, ge=0.0)
    depth_scaled_delta: bool = True


class WallEffect(_Strict):
    """Rigid pool walls and the Coulomb friction of a link sliding along one."""

    enabled: bool = False
    friction: float = Field(0.3, ge=0.0)


class ServoEffect(_Strict):
    """Servo imperfections: calibration offsets [rad] and scales per servo (drawn from
    offset_std and scale_std with the seed unless listed), backlash [rad] (total play) and
    max_rate [rad/s], the speed limit under load (null: the no-load rate)."""

    enabled: bool = False
    offset_std: float = Field(0.03, ge=0.0)
    scale_std: float = Field(0.04, ge=0.0)
    offsets: list[float] | None = None
    scales: list[float] | None = None
    backlash: float = Field(0.01, ge=0.0)
    max_rate: float | None = Field(5.2, gt=0.0)


class SimSettings(_Strict):
    """session.hardware.sim after its preset: the simulated water, Motive and start.

    pool_delta: added-mass factor of the pool's water; natnet_version: bitstream;
    mocap_rate [Hz]; marker_noise [m] per coordinate; occlusion_rate: fraction of
    link-frames untracked; occlusion_duration [s]; drop_rate: fraction of frames never sent;
    flip_rate: fraction of link-frames streamed turned by pi; flip_duration [s];
    latency_jitter [s]: scale of the half-normal extra delay of each frame; current (vx, vy)
    [m/s]; start_pose (x, y, beta) [m, m, rad] of the base link in the pool frame; seed of
    every random draw; step [s] of the pool's integration; drag, immersion, walls, servos:
    the effects.
    """

    preset: Literal['perfect', 'lab'] = 'perfect'
    pool_delta: float = Field(DEFAULT_POOL_DELTA, gt=0.0, le=1.0)
    natnet_version: str = '4.1'
    mocap_rate: float = Field(DEFAULT_RATE_HZ, gt=0.0, le=MAX_RATE_HZ)
    marker_noise: float = Field(0.0, ge=0.0)
    occlusion_rate: float = Field(0.0, ge=0.0, lt=1.0)
    occlusion_duration: float = Field(DEFAULT_OCCLUSION_DURATION, gt=0.0)
    drop_rate: float = Field(0.0, ge=0.0, lt=1.0)
    flip_rate: float = Field(0.0, ge=0.0, lt=1.0)
    flip_duration: float = Field(DEFAULT_FLIP_DURATION, gt=0.0)
    latency_jitter: float = Field(0.0, ge=0.0)
    current: tuple[float, float] = (0.0, 0.0)
    start_pose: tuple[float, float, float] | None = None
    seed: int = Field(0, ge=0)
    step: float = Field(DEFAULT_STEP, gt=0.0, le=0.01)
    drag: DragEffect = DragEffect()
    immersion: ImmersionEffect = ImmersionEffect()
    walls: WallEffect = WallEffect()
    servos: ServoEffect = ServoEffect()

    @field_validator('natnet_version', mode='before')
    @classmethod
    def _known_version(cls, value: Any) -> str:
        try:
            version = Version.parse(str(value))
        except ValueError:
            version = None
        if version not in SUPPORTED_VERSIONS:
            raise ValueError(f'must be one of {", ".join(map(str, SUPPORTED_VERSIONS))}')
        return str(version)

    @field_validator('current', 'start_pose')
    @classmethod
    def _finite(cls, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if value is not None and not all(map(math.isfinite, value)):
            raise ValueError('must be finite numbers')
        return value

    @property
    def version(self) -> Version:
        return Version.parse(self.natnet_version)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> SimSettings:
        """The preset named in `data` (default perfect) with `data` merged over it; `where`
        prefixes the one-line error of a bad key or value."""
        if not isinstance(data, Mapping):
            raise SimConfigError(f'{where}: must be a mapping')
        preset = data.get('preset', 'perfect')
        if preset not in PRESETS:
            raise SimConfigError(
                f'{where}.preset: must be one of {", ".join(PRESETS)}, got {preset!r}'
            )
        try:
            return cls.model_validate(_merged(PRESETS[preset], data))
        except ValidationError as error:
            first = error.errors()[0]
            key = '.'.join(str(part) for part in first['loc'])
            value = first.get('input')
            known = ', '.join(cls.model_fields) if first['type'] == 'extra_forbidden' else ''
            detail = f' (known: {known})' if known and len(first['loc']) == 1 else ''
            raise SimConfigError(
                f'{where}.{key}: {first["msg"].lower()}, got {value!r}{detail}'
            ) from None

    # ---- what the components take -------------------------------------------------------
    def drafts(self, swimmer: Swimmer, density: float = 1000.0) -> np.ndarray:
        """Each link's draft [m] from its mass and the water's density [kg/m^3]."""
        mass = np.full(swimmer.n_links, self.immersion.link_mass)
        mass[swimmer.base_link] += self.immersion.base_extra_mass
        return mass / (density * math.pi * swimmer.a * swimmer.b)

    def pool_settings(self, swimmer: Swimmer, length: float, width: float) -> PoolSettings:
        """The pool's settings for this robot in a pool of length x width [m]."""
        depths = factors = resistance = None
        if self.immersion.enabled or self.drag.enabled:
            drafts = self.drafts(swimmer)
            if not self.immersion.enabled:
                drafts = np.full(swimmer.n_links, drafts.mean())
            elif self.immersion.depth_scaled_delta:
                factors = tuple(drafts / drafts.mean())
            depths = tuple(drafts)
        if self.drag.enabled:
            coefficients = DragCoefficients(
                self.drag.normal_cd,
                self.drag.tangential_cd,
                WATER_KINEMATIC_VISCOSITY,
                self.drag.frequency,
            )
            immersed = swimmer.immersed(depths)
            resistance = LinkResistance.from_geometry(immersed, coefficients).scaled(
                self.drag.scale if self.drag.viscous else 0.0, self.drag.scale
            )
        return PoolSettings(
            delta=self.pool_delta,
            current=self.current,
            step=self.step,
            length=length,
            width=width,
            resistance=resistance,
            depths=depths,
            added_mass_factors=factors,
            walls=self.walls.enabled,
            wall_friction=self.walls.friction,
        )

    def servo_errors(self, n_servos: int) -> ServoErrors:
        """Per-servo imperfections (none unless servos.enabled)."""
        if not self.servos.enabled:
            return ServoErrors.none(n_servos)
        servos = self.servos
        rng = np.random.default_rng([self.seed, 1])
        offsets = servos.offsets or list(rng.normal(0.0, servos.offset_std, n_servos))
        scales = servos.scales or list(1.0 + rng.normal(0.0, servos.scale_std, n_servos))
        for name, values in (('offsets', offsets), ('scales', scales)):
            if len(values) != n_servos:
                raise SimConfigError(
                    f'servos.{name}: need one value per servo ({n_servos}), got {len(values)}'
                )
        max_rate = None if servos.max_rate is None else (servos.max_rate,) * n_servos
        return ServoErrors(tuple(offsets), tuple(scales), (servos.backlash,) * n_servos, max_rate)


def _merged(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """base with override merged over it, mappings key by key (neither is changed)."""
    result = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(result.get(key), Mapping):
            result[key] = _merged(result[key], value)
        else:
            result[key] = copy.deepcopy(value)
    return result
