"""What the simulated hardware runs with, from its own file (sim/schema.py `SimHardwareFile`).

`write_sim_config` writes a `sim_hardware:` file, `load_sim_setup` reads one, `sim_setup`
turns a validated section into a `SimSetup`: the robot, the servo calibration (the driver's
view, which the wire log decodes with), the Motive rigid bodies and up axis, the pool
settings and the rig's truth, the gait and the ports. Whoever starts the simulated hardware
resolves that section (absolute paths, every default filled); nothing here knows another
package's file format. No ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from swimmer_driver.mocap.mapping import load_mocap
from swimmer_driver.servo.calibration import Calibration, load_calibration
from swimmer_driver.sim.markers import MocapBody
from swimmer_driver.sim.rig import RigSettings
from swimmer_driver.sim.schema import SimConfig, SimHardwareFile, SimHardwareSection
from swimmer_model.config.gait import GaitConfig
from swimmer_model.config.pool_geometry import LAB_POOL, PoolGeometry
from swimmer_model.config.robot import RobotConfig, load_robot
from swimmer_model.config.schema import ConfigError, Problem, validate
from swimmer_model.config.yaml_file import read_yaml

SECTION = 'sim_hardware'  # the file's one key


@dataclass(frozen=True)
class SimSetup:
    """The simulated hardware's configuration, loaded."""

    source: str  # the file it came from, named in messages
    robot: RobotConfig
    calibration: Calibration
    bodies: tuple[MocapBody, ...]
    up_axis: str
    settings: SimConfig
    gait: GaitConfig | None = None
    pool: PoolGeometry = LAB_POOL  # the mocap configuration's pool
    serial_tcp_port: int | None = None  # None: a pty
    natnet_port: int = 0

    @property
    def rig(self) -> RigSettings:
        """The rig's truth (settings.rig)."""
        return self.settings.rig


def write_sim_config(section: SimHardwareSection, path: Path) -> Path:
    """Write the section as the file `sim_hardware --config` reads; its path."""
    document = {SECTION: section.model_dump(mode='json')}
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def load_sim_setup(path: str | Path) -> SimSetup:
    """Read a simulated hardware file and the robot, servo and mocap files it names;
    ConfigError (one line per problem) if any of them is bad."""
    source = str(Path(path).resolve())
    document, lines, _ = read_yaml(source, 'a simulated hardware YAML file')
    section = validate(SimHardwareFile, document, source, lines).sim_hardware
    calibration = load_calibration(section.servos)
    # again, with the rule that needs the calibration (the rig's wiring)
    context = {'calibration': calibration}
    section = validate(SimHardwareFile, document, source, lines, context=context).sim_hardware
    return sim_setup(section, source, calibration)


def sim_setup(
    section: SimHardwareSection, source: str, calibration: Calibration | None = None
) -> SimSetup:
    """The setup of a validated section (its calibration, if already loaded); ConfigError
    naming `source` and the section's key when the files do not fit together."""
    robot = load_robot(section.robot)
    calibration = calibration or load_calibration(section.servos)
    if calibration.names != robot.joint_names:
        raise config_error(
            source,
            'servos',
            f'servo calibration joints {calibration.names} differ '
            f"from the robot's joints {robot.joint_names}",
        )
    mapping = load_mocap(section.mocap, robot.swimmer.n_links)
    bodies = []
    for entry in mapping.entries:
        if entry.name is None or entry.id is None:
            raise ConfigError(
                [
                    Problem(
                        section.mocap,
                        None,
                        'mocap.rigid_bodies',
                        f'{entry}: the simulated Motive needs both a name and an id',
                    )
                ]
            )
        bodies.append(MocapBody(entry.link, entry.name, entry.id))
    rig = section.settings.rig
    if rig.rigid_bodies is not None:
        bodies = [MocapBody(body.link, body.name, body.id) for body in rig.rigid_bodies]
    return SimSetup(
        source,
        robot,
        calibration,
        tuple(bodies),
        rig.motive_up_axis or mapping.up_axis,
        section.settings,
        section.gait,
        mapping.pool,
        section.serial_tcp_port,
        section.natnet_port,
    )


def config_error(source: str, key: str, problem: str, allowed: str = '') -> ConfigError:
    """One line naming `source` and the key of its sim_hardware section."""
    return ConfigError([Problem(source, None, f'{SECTION}.{key}', problem, allowed)])
