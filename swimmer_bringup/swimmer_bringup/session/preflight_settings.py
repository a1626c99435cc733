"""session.preflight: what the preflight expects of the rig and how far it moves it.

preflight:
  run_first: false          # the session runner runs the preflight before any node
  natnet_version: "4.1"     # what Motive must stream
  mocap_rate: 100.0         # [Hz] Motive's frame rate, within rate_tolerance (fraction)
  max_marker_error: 0.002   # [m] mean marker error of each rigid body
  min_tracked: 0.95         # fraction of frames each rigid body must be tracked in
  plane_tolerance: 0.05     # [m] link heights from the water plane (pool z = 0)
  max_tilt: 0.175           # [rad] link tilt from the vertical
  wall_margin: 0.10         # [m] clearance of every link's outline to the walls
  joint_step: 0.1           # [rad] the step each joint is moved by, alone
  joint_rate: 0.5           # [rad/s] how fast
  step_tolerance: 0.3       # fraction: moved by step*(1 +- this); others below step*this
  hold: 0.6                 # [s] settling time at each end of a step

A `Strict` section of the session schema (swimmer_bringup.session.schema). Pure.
"""

from __future__ import annotations

from pydantic import Field

from swimmer_driver.sim.schema import NatNetVersion
from swimmer_model.config.schema import Strict, declared


class PreflightSettings(Strict):
    """session.preflight (see the module docstring)."""

    run_first: bool = Field(False, description='the session runner runs the preflight first')
    natnet_version: NatNetVersion = Field('4.1', description='what Motive must stream')
    mocap_rate: float = declared(100.0, 'Hz', "Motive's frame rate", gt=0.0)
    rate_tolerance: float = declared(0.1, '', 'of mocap_rate', gt=0.0, lt=1.0)
    max_marker_error: float = declared(0.002, 'm', 'mean marker error of each rigid body', gt=0.0)
    min_tracked: float = declared(
        0.95, '', 'fraction of frames each rigid body is tracked in', gt=0.0, lt=1.0
    )
    plane_tolerance: float = declared(0.05, 'm', 'link heights from the water plane', gt=0.0)
    max_tilt: float = declared(0.175, 'rad', 'link tilt from the vertical', gt=0.0)
    wall_margin: float = declared(0.10, 'm', "clearance of the links' outline to the walls", ge=0.0)
    joint_step: float = declared(0.1, 'rad', 'each joint is moved by, alone', gt=0.0, le=0.3)
    joint_rate: float = declared(0.5, 'rad/s', 'how fast', gt=0.0, le=2.0)
    step_tolerance: float = declared(
        0.3, '', 'moved by step*(1 +- this), the others below step*this', gt=0.0, lt=1.0
    )
    hold: float = declared(0.6, 's', 'settling time at each end of a step', gt=0.0)
