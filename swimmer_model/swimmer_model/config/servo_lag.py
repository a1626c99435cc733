"""The servo lag file: each joint's measured response, kept per robot for the next session.

    servo_lag:
      joints: [joint_1, joint_2]
      lag: [0.051, 0.049]      # [s] measured joint angle behind the command
      ratio: [0.997, 0.998]    # measured / commanded swing
      frequency: 0.5           # [Hz] of the gait it was measured at
      windows: 12              # whole cycles in the estimate

Written by the gait generator (lag_compensation) when it stops, atomically; read when it
starts. Pure: no rclpy.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml
from pydantic import Field

from swimmer_model.config.schema import Strict
from swimmer_model.config.yaml_file import load_model


class ServoLag(Strict):
    joints: list[str] = Field(min_length=1, description='joint names, chain order')
    lag: list[float] = Field(
        min_length=1, description='[s] measured joint angle behind the command'
    )
    ratio: list[float] = Field(min_length=1, description='measured / commanded swing')
    frequency: float = Field(gt=0.0, description='[Hz] gait frequency of the measurement')
    windows: int = Field(ge=1, description='whole cycles in the estimate')


class ServoLagFile(Strict):
    servo_lag: ServoLag


def load_servo_lag(path: str | Path) -> ServoLag:
    """The file's response; ConfigError (one line per problem) if it is not one."""
    return load_model(path, ServoLagFile, what='servo lag file')[0].servo_lag


def save_servo_lag(path: str | Path, lag: ServoLag) -> None:
    """Write the response to path whole or not at all (a temporary file renamed over it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f'.{path.name}.tmp')
    temporary.write_text(yaml.safe_dump({'servo_lag': lag.model_dump()}, sort_keys=False))
    os.replace(temporary, path)
