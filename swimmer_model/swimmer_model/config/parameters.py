"""Parameters of swimmer_model's nodes (gait_generator, model), declared once as schemas.

The nodes declare their ROS parameters from these (swimmer_model.ros.params.param_specs:
defaults, ranges, units, descriptions), and a session's `nodes:` section is checked against
the same schemas before any process starts. The gait generator's gait parameters are
`GaitConfig`'s. Pure.
"""

from pydantic import Field

from swimmer_model.config.schema import Strict, declared


class GaitGeneratorParams(Strict):
    """gait_generator's own parameters (its gait parameters are GaitConfig's)."""

    robot_config: str = Field('', description='robot YAML (geometry, joint names and limits)')
    rate: float = declared(50.0, 'Hz', 'setpoint rate', ge=1.0, le=200.0)
    autostart: bool = Field(False, description='start the gait of the parameters at once')
    autostart_subscribers: int = declared(
        0,
        description='with autostart, wait until this many subscribers (driver, model, recorder) '
        'have matched, so none misses the first cycle',
        ge=0,
        le=100,
    )
    lower: list[float] = declared(
        [], 'rad', "per-joint lower limits in force (the servos' if tighter); unset: the robot's"
    )
    upper: list[float] = declared([], 'rad', "per-joint upper limits in force; unset: the robot's")
    max_rate: list[float] = declared(
        [], 'rad/s', "per-joint rate limits in force; unset: the robot's"
    )
    servo_bandwidth: float = declared(
        0.0, 'Hz', 'bandwidth of the servos, 0 = not known (no bandwidth check)', ge=0.0, le=100.0
    )
    source: str = Field(
        '', description="prefix of the gait ids, '<source>/<family>-<n>' (a session: its run id)"
    )
    allow_external_commands: bool = Field(
        True, description='accept set_gait requests and gait parameter changes (a session: false)'
    )


class ModelParams(Strict):
    """model's parameters: the live perfect-fluid prediction."""

    robot_config: str = Field('', description='robot YAML (geometry, joints)')
    delta: float = declared(0.05, '', 'added-mass factor of the prediction', ge=0.001, le=1.0)
    outline_rate: float = declared(
        10.0, 'Hz', 'rate of the outline markers, 0 = none', ge=0.0, le=100.0
    )
    frame_id: str = Field('pool', description='frame of the outline markers')
