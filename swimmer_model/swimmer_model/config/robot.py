"""A robot configuration file: the swimmer's geometry plus its joints' names and limits.

The geometry goes through `Swimmer.from_robot_dict`; this adds what the hardware bounds:
each joint's angle limits [rad] and rate limit [rad/s], used to refuse infeasible gaits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swimmer_model.config.yaml_file import read_yaml
from swimmer_model.physics.geometry import GeometryError, Swimmer


class RobotConfigError(ValueError):
    """A robot YAML that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class RobotConfig:
    """Geometry and joint limits of one robot."""

    name: str
    swimmer: Swimmer
    joint_names: tuple[str, ...]
    lower: np.ndarray  # [rad] per joint
    upper: np.ndarray  # [rad] per joint
    max_rate: np.ndarray  # [rad/s] per joint

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.swimmer.links)


def load_robot(path: str | Path) -> RobotConfig:
    """Read and validate a robot YAML (swimmer_bringup/config/robot_*.yaml)."""
    path = Path(path)
    document, _ = read_yaml(path, RobotConfigError)
    try:
        swimmer = Swimmer.from_robot_dict(document)
    except GeometryError as error:
        raise RobotConfigError(f'{path}: {error}') from None
    robot = document['robot']
    joints = robot.get('joints')
    if not isinstance(joints, list) or len(joints) != swimmer.n_joints:
        raise RobotConfigError(
            f'{path}: robot.joints needs {swimmer.n_joints} entries '
            f'(one per joint of {swimmer.n_links} links)'
        )
    names, lower, upper, rate = [], [], [], []
    for index, joint in enumerate(joints):
        try:
            names.append(str(joint['name']))
            lower.append(float(joint['lower']))
            upper.append(float(joint['upper']))
            rate.append(float(joint['max_rate']))
        except (TypeError, KeyError, ValueError) as error:
            raise RobotConfigError(
                f'{path}: robot.joints[{index}]: missing or bad {error}'
            ) from None
        if not (
            lower[-1] < upper[-1]
            and rate[-1] > 0
            and all(map(math.isfinite, (lower[-1], upper[-1], rate[-1])))
        ):
            raise RobotConfigError(
                f'{path}: robot.joints[{index}]: need lower < upper and max_rate > 0, all finite'
            )
    return RobotConfig(
        str(robot.get('name', path.stem)),
        swimmer,
        tuple(names),
        np.array(lower),
        np.array(upper),
        np.array(rate),
    )
