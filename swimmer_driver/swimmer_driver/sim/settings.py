"""What the simulated pool's components take from a `SimConfig` (sim/schema.py): the pool's
settings for a robot in a pool (drag from the links' drafts, immersion, walls) and the
servos' imperfections. The numbers' origins: swimmer_driver/doc/pool.md. Pure.
"""

from __future__ import annotations

import math

import numpy as np

from swimmer_driver.sim.configuration import config_error
from swimmer_driver.sim.pool import PoolSettings
from swimmer_driver.sim.schema import SimConfig
from swimmer_driver.sim.servos import ServoErrors
from swimmer_model.config.pool_geometry import PoolGeometry
from swimmer_model.physics.drag import WATER_KINEMATIC_VISCOSITY, DragCoefficients, LinkResistance
from swimmer_model.physics.geometry import Swimmer

WATER_DENSITY = 1000.0  # [kg/m^3]


def drafts(config: SimConfig, swimmer: Swimmer) -> np.ndarray:
    """Each link's draft [m] from its mass (immersion.link_mass, plus base_extra_mass on the
    base link): a floating link displaces its own mass of water."""
    mass = np.full(swimmer.n_links, config.immersion.link_mass)
    mass[swimmer.base_link] += config.immersion.base_extra_mass
    return mass / (WATER_DENSITY * math.pi * swimmer.a * swimmer.b)


def pool_settings(config: SimConfig, swimmer: Swimmer, pool: PoolGeometry) -> PoolSettings:
    """The pool's settings for this robot in this pool."""
    depths = factors = resistance = None
    if config.immersion.enabled or config.drag.enabled:
        draft = drafts(config, swimmer)
        if not config.immersion.enabled:
            draft = np.full(swimmer.n_links, draft.mean())
        elif config.immersion.depth_scaled_delta:
            factors = tuple(draft / draft.mean())
        depths = tuple(draft)
    if config.drag.enabled:
        drag = config.drag
        coefficients = DragCoefficients(
            drag.normal_cd, drag.tangential_cd, WATER_KINEMATIC_VISCOSITY, drag.frequency
        )
        immersed = swimmer.immersed(depths)
        resistance = LinkResistance.from_geometry(immersed, coefficients, WATER_DENSITY).scaled(
            drag.scale if drag.viscous else 0.0, drag.scale
        )
    return PoolSettings(
        delta=config.pool_delta,
        current=tuple(config.current),
        step=config.step,
        length=pool.length,
        width=pool.width,
        resistance=resistance,
        depths=depths,
        added_mass_factors=factors,
        walls=config.walls.enabled,
        wall_friction=config.walls.friction,
    )


def servo_errors(config: SimConfig, n_servos: int, source: str = '<memory>') -> ServoErrors:
    """Per-servo imperfections (none unless servos.enabled); ConfigError naming `source`'s
    sim_hardware.settings.servos key if listed offsets or scales are not one per servo."""
    if not config.servos.enabled:
        return ServoErrors.none(n_servos)
    servos = config.servos
    rng = np.random.default_rng([config.seed, 1])
    offsets = servos.offsets or list(rng.normal(0.0, servos.offset_std, n_servos))
    scales = servos.scales or list(1.0 + rng.normal(0.0, servos.scale_std, n_servos))
    for name, values in (('offsets', offsets), ('scales', scales)):
        if len(values) != n_servos:
            raise config_error(
                source,
                f'settings.servos.{name}',
                f'{len(values)} values for {n_servos} servos',
                'one value per servo',
            )
    max_rate = None if servos.max_rate is None else (servos.max_rate,) * n_servos
    return ServoErrors(tuple(offsets), tuple(scales), (servos.backlash,) * n_servos, max_rate)
