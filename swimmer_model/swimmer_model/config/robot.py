"""A robot configuration file: the swimmer's geometry plus its joints' names and limits.

swimmer_bringup/config/robot_*.yaml, declared by `RobotFile`: the links' semi-axes and joint
offsets [m], the body-frame link, the added-mass factor delta, and each joint's angle limits
[rad] and rate limit [rad/s], used to refuse infeasible gaits. Pure.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from swimmer_model.config.schema import ConfigError, Problem, Strict, declared, refuse, validate
from swimmer_model.config.yaml_file import load_model, parse_yaml
from swimmer_model.physics.geometry import GeometryError, Link, Swimmer

MAX_JOINT_ANGLE = 3.14159  # [rad]: a joint beyond +/- pi folds the chain onto itself


class LinkConfig(Strict):
    """One elliptic link: semi-axes a (along the link), b, and joint offset l [m]."""

    name: str = Field(min_length=1)
    a: float = declared(unit='m', description='semi-axis along the link', gt=0.0)
    b: float = declared(unit='m', description='semi-axis across the link', gt=0.0)
    l: float = declared(unit='m', description='centre to joint distance', gt=0.0)  # noqa: E741

    @model_validator(mode='after')
    def _joint_outside(self) -> LinkConfig:
        if self.l < self.a:
            raise refuse('l', f'{self.l:g} m is inside the ellipse (a = {self.a:g} m)', '>= a')
        return self


class JointConfig(Strict):
    """One joint: angle limits [rad] and rate limit [rad/s]."""

    name: str = Field(min_length=1)
    lower: float = declared(unit='rad', ge=-MAX_JOINT_ANGLE, le=0.0)
    upper: float = declared(unit='rad', ge=0.0, le=MAX_JOINT_ANGLE)
    max_rate: float = declared(unit='rad/s', gt=0.0, le=100.0)

    @model_validator(mode='after')
    def _ordered(self) -> JointConfig:
        if self.lower >= self.upper:
            raise refuse('upper', f'{self.upper:g} is not above lower {self.lower:g}', '> lower')
        return self


class RobotSection(Strict):
    """robot: geometry, joints and added-mass factor."""

    name: str = Field(min_length=1)
    base_link: int | None = declared(
        None, description='0-based body-frame link, null: middle', ge=0
    )
    links: list[LinkConfig] = Field(min_length=2)
    joints: list[JointConfig]
    delta: float = declared(unit='', description='added-mass factor', gt=0.0, le=1.0)

    @model_validator(mode='after')
    def _consistent(self) -> RobotSection:
        n = len(self.links)
        if len(self.joints) != n - 1:
            raise refuse('joints', f'{len(self.joints)} entries for {n} links', f'{n - 1} entries')
        if self.base_link is not None and self.base_link >= n:
            raise refuse('base_link', f'{self.base_link} is not a link', f'0..{n - 1}')
        for what, names in (('links', self.links), ('joints', self.joints)):
            seen = [item.name for item in names]
            repeated = sorted({v for v in seen if seen.count(v) > 1})
            if repeated:
                raise refuse(what, f'name {repeated[0]!r} appears twice', 'unique names')
        return self


class RobotFile(Strict):
    """A robot YAML file."""

    robot: RobotSection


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


def tighter_limits(
    robot: RobotConfig,
    lower: Sequence[float] = (),
    upper: Sequence[float] = (),
    max_rate: Sequence[float] = (),
) -> RobotConfig:
    """The robot with each joint's limits narrowed to the given ones (e.g. the servos'): per
    joint the tighter of the two is in force; an empty sequence keeps the robot's. The one
    place the robot's and the servos' limits are combined."""
    narrowed = {}
    for name, given, pick in (
        ('lower', lower, np.maximum),
        ('upper', upper, np.minimum),
        ('max_rate', max_rate, np.minimum),
    ):
        own = getattr(robot, name)
        narrowed[name] = own if len(given) == 0 else pick(own, np.asarray(given, dtype=float))
    return replace(robot, **narrowed)


def robot_config(section: RobotSection, source: str = '<memory>') -> RobotConfig:
    """The RobotConfig of a validated robot section."""
    links = tuple(Link(k.a, k.b, k.l, name=k.name) for k in section.links)
    base = (len(links) - 1) // 2 if section.base_link is None else section.base_link
    try:
        swimmer = Swimmer(links, base, delta=section.delta, name=section.name)
    except GeometryError as error:
        raise ConfigError([Problem(source, None, 'robot', str(error))]) from None
    joints = section.joints
    return RobotConfig(
        section.name,
        swimmer,
        tuple(j.name for j in joints),
        np.array([j.lower for j in joints]),
        np.array([j.upper for j in joints]),
        np.array([j.max_rate for j in joints]),
    )


def load_robot(path: str | Path) -> RobotConfig:
    """Read and validate a robot YAML (swimmer_bringup/config/robot_*.yaml); ConfigError."""
    document, _ = load_model(path, RobotFile, what='a robot YAML file')
    return robot_config(document.robot, str(path))


def robot_from_text(text: str, source: str) -> RobotConfig:
    """A robot YAML given as text (e.g. a recording's metadata); ConfigError."""
    document, lines = parse_yaml(text, source)
    return robot_config(validate(RobotFile, document, source, lines).robot, source)
