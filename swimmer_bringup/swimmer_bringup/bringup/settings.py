"""session.preflight: what the preflight expects of the rig and how far it moves it.

preflight:
  run_first: false          # the session runner runs the preflight before any node
  natnet_version: "4.1"     # what Motive must stream
  mocap_rate: 100.0         # [Hz] Motive's frame rate, within rate_tolerance (fraction)
  max_marker_error: 0.002   # [m] mean marker error of each rigid body
  min_tracked: 0.95         # fraction of frames each rigid body must be tracked in
  plane_tolerance: 0.05     # [m] link heights from the water plane (pool z = 0)
  max_tilt: 0.175           # [rad] link tilt from the vertical
  pool: [4.01, 1.51]        # [m] inner length (x) and width (y) of the pool
  wall_margin: 0.10         # [m] clearance of every link's outline to the walls
  joint_step: 0.1           # [rad] the step each joint is moved by, alone
  joint_rate: 0.5           # [rad/s] how fast
  step_tolerance: 0.3       # fraction: moved by step*(1 +- this); others below step*this
  hold: 0.6                 # [s] settling time at each end of a step
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from swimmer_driver.natnet.version import SUPPORTED_VERSIONS, Version
from swimmer_model.config.validation import validation_line

Positive = Annotated[float, Field(gt=0.0)]
Fraction = Annotated[float, Field(gt=0.0, lt=1.0)]


class PreflightSettings(BaseModel):
    """session.preflight (see the module docstring for units)."""

    model_config = ConfigDict(extra='forbid', frozen=True)

    run_first: bool = False
    natnet_version: str = '4.1'
    mocap_rate: Positive = 100.0
    rate_tolerance: Fraction = 0.1
    max_marker_error: Positive = 0.002
    min_tracked: Fraction = 0.95
    plane_tolerance: Positive = 0.05
    max_tilt: Positive = 0.175
    pool: tuple[Positive, Positive] = (4.01, 1.51)
    wall_margin: Annotated[float, Field(ge=0.0)] = 0.10
    joint_step: Annotated[float, Field(gt=0.0, le=0.3)] = 0.1
    joint_rate: Annotated[float, Field(gt=0.0, le=2.0)] = 0.5
    step_tolerance: Fraction = 0.3
    hold: Positive = 0.6

    @field_validator('natnet_version', mode='before')
    @classmethod
    def _supported(cls, value: Any) -> str:
        try:
            version = Version.parse(str(value))
        except ValueError:
            version = None
        if version not in SUPPORTED_VERSIONS:
            raise ValueError(f'must be one of {", ".join(map(str, SUPPORTED_VERSIONS))}')
        return str(value)


def parse_preflight(data: Any, where: str) -> PreflightSettings:
    """Validate session.preflight (None: the defaults); ValueError with one line."""
    try:
        return PreflightSettings.model_validate(data or {})
    except ValidationError as error:
        raise ValueError(validation_line(error, where)) from None
