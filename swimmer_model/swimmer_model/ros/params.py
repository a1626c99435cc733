"""Node parameters declared once, as data: the same specs declare them and print --help.

`param_specs` derives the specs from a node's parameter schema (swimmer_model.config.schema
models: default, unit, range, description), so the node, its --help and the session check
share one declaration.
"""

import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from swimmer_model.config.schema import bounds


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default, description, and an optional inclusive range."""

    name: str
    default: bool | int | float | str | list
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """The ParameterDescriptor with the range in the type ROS expects."""
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.low is not None and self.high is not None:
            if isinstance(self.default, bool):
                raise ValueError(f'{self.name}: a bool parameter has no range')
            if isinstance(self.default, int):
                descriptor.integer_range = [
                    IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)
                ]
            else:
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(self.low), to_value=float(self.high))
                ]
        return descriptor

    def help_line(self) -> str:
        """One line of --help: name, default, range, description."""
        bounds = f' [{self.low}, {self.high}]' if self.low is not None else ''
        return f'  {self.name} (default {self.default!r}){bounds}: {self.description}'


def declare(node: Node, specs: tuple[ParamSpec, ...]) -> dict:
    """Declare every spec on node; return the current values by name."""
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())
    return {spec.name: node.get_parameter(spec.name).value for spec in specs}


def help_text(description: str, specs: tuple[ParamSpec, ...]) -> str:
    """The parameter section of a node's --help."""
    lines = [description, '', 'parameters (set with --ros-args -p NAME:=VALUE):']
    lines += [spec.help_line() for spec in specs]
    return '\n'.join(lines)


_EMPTY_LIST = {float: [0.0], str: [''], int: [0]}  # ROS infers a list's type from its default


def param_specs(model: type[BaseModel], defaults: Mapping[str, Any] | None = None) -> tuple:
    """One ParamSpec per field of a parameter schema; `defaults` replaces a field's default
    (a field without one must get one here: a ROS parameter always has a value)."""
    specs = []
    for name, field in model.model_fields.items():
        default = (defaults or {}).get(name, field.default)
        annotation = field.annotation
        if typing.get_origin(annotation) is list and default == []:
            default = _EMPTY_LIST[typing.get_args(annotation)[0]]
        extra = field.json_schema_extra or {}
        description = field.description or name
        if extra.get('unit'):
            description += f' [{extra["unit"]}]'
        if typing.get_origin(annotation) is Literal:
            description += ', one of ' + ', '.join(map(str, typing.get_args(annotation)))
        low, high = bounds(field)
        specs.append(
            ParamSpec(name, default, description, low, high, read_only=not extra.get('dynamic'))
        )
    return tuple(specs)
