"""Parameters of swimmer_model's nodes (gait_generator, model, steering), declared once as
schemas.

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
    lag_compensation: bool = Field(
        False,
        description="lead the commands by the servos' lag and swing ratio, estimated each "
        'cycle from the mocap (the state topic) and kept in servo_lag_file',
    )
    servo_lag_file: str = Field(
        '', description='servo lag file of this robot: read at start, written at the end'
    )
    command_key_file: str = Field(
        '',
        description="the session's command key file (owner-only, swimmer_model.trust): sign "
        "the setpoints, take only modulations signed with it ('' = none: nothing checked)",
    )


class ModelParams(Strict):
    """model's parameters: the live perfect-fluid prediction."""

    robot_config: str = Field('', description='robot YAML (geometry, joints)')
    delta: float = declared(0.05, '', 'added-mass factor of the prediction', ge=0.001, le=1.0)
    outline_rate: float = declared(
        10.0, 'Hz', 'rate of the outline markers, 0 = none', ge=0.0, le=100.0
    )
    frame_id: str = Field('pool', description='frame of the outline markers')


class SteeringParams(Strict):
    """steering's parameters: the goal, the pool's walls and how far it may bend the gait."""

    robot_config: str = Field('', description='robot YAML (geometry, joint names and limits)')
    goal: str = Field(
        '',
        description="the goal as YAML or JSON text, e.g. '{mode: heading, heading: 0.0}' "
        "(swimmer_model.control.goals); '' = hold the heading the gait starts with",
    )
    max_offset: float = declared(
        0.3,
        'rad',
        'largest offset gamma it commands (also kept within the joint limits)',
        gt=0.0,
        le=1.0,
    )
    approach_amplitude: float = declared(
        0.0,
        'rad',
        "the gait's amplitude for the last strides to a waypoint or return pose, where the full "
        "gait's measured stride would step over the arrival circle (the lab water); below the "
        "gait's amplitude; 0 = always the full amplitude",
        ge=0.0,
        le=1.5,
    )
    pool_length: float = declared(
        4.01, 'm', "the pool's inner length along x, 0 = no walls", ge=0.0, le=100.0
    )
    pool_width: float = declared(
        1.51, 'm', "the pool's inner width along y, 0 = no walls", ge=0.0, le=100.0
    )
    wall_margin: float = declared(0.10, 'm', 'closest the links may come to a wall', ge=0.0, le=1.0)
    servo_lag: float = declared(
        0.05,
        's',
        'the pose used is the first at or after each boundary plus this (the servos follow '
        'the setpoints about 50 ms late, so the measured shape is at its boundary then)',
        ge=0.0,
        le=1.0,
    )
    state_timeout: float = declared(
        0.5, 's', 'a boundary with no valid pose within this holds the gait', gt=0.0, le=10.0
    )
    lower: list[float] = declared(
        [], 'rad', "per-joint lower limits in force (the servos' if tighter); unset: the robot's"
    )
    upper: list[float] = declared([], 'rad', "per-joint upper limits in force; unset: the robot's")
    max_rate: list[float] = declared(
        [], 'rad/s', "per-joint rate limits in force; unset: the robot's"
    )
    diagnostics_period: float = declared(1.0, 's', 'period of /diagnostics', gt=0.0, le=60.0)
    allow_external_commands: bool = Field(
        True, description='accept set_steering_goal requests (a session: its ros setting)'
    )
    command_key_file: str = Field(
        '',
        description="the session's command key file (owner-only, swimmer_model.trust): sign "
        "the modulations ('' = none: unsigned)",
    )
