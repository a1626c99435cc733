"""servo_driver's parameters, declared once: the node declares its ROS parameters from this
schema and a session's `nodes.servo_driver` section is checked against it. Pure."""

from collections.abc import Mapping
from typing import Any, Literal

from pydantic import Field

from swimmer_driver.servo.calibration import Calibration
from swimmer_driver.servo.core import (
    DEFAULT_FAILSAFE_TIMEOUT,
    DEFAULT_WATCHDOG_TIMEOUT,
    FailsafePose,
)
from swimmer_driver.servo.multi import (
    DEFAULT_DSM_SUB_PROTOCOL,
    DSM_DEFAULT_CHANNELS,
    DSM_MAX_CHANNELS,
    DSM_MIN_CHANNELS,
    FRAME_PERIOD,
    PROTOCOL_DSM,
    RX_NUM_MASK,
    MultiFrame,
    dsm_option,
    parse_dsm_sub_protocol,
)
from swimmer_model.config.schema import Strict, declared


class ServoDriverParams(Strict):
    """servo_driver: the MULTI module's port and protocol, frame timing and the watchdog."""

    calibration: str = Field('', description='servo calibration YAML (joints, channels, limits)')
    port: str = Field(
        '', description='pyserial URL of the MULTI module: a device, a pty, socket://host:port'
    )
    frame_period: float = declared(FRAME_PERIOD, 's', 'time between frames', ge=0.005, le=0.1)
    watchdog_timeout: float = declared(
        DEFAULT_WATCHDOG_TIMEOUT,
        's',
        'setpoint age after which the pose held returns to neutral',
        ge=0.02,
        le=10.0,
    )
    sub_protocol: str = Field(
        DEFAULT_DSM_SUB_PROTOCOL.name,
        description='DSM sub-type: DSM2_1F, DSM2_2F, DSMX_1F, DSMX_2F, AUTO, LEGACY_DSM2, '
        'LEGACY_DSMX (older firmware) or a number 0..7',
    )
    rx_num: int = declared(0, '', 'receiver number the module is bound to', ge=0, le=RX_NUM_MASK)
    low_power: bool = Field(False, description='transmit at the low RF power (bench)')
    dsm_channels: int = declared(
        DSM_DEFAULT_CHANNELS,
        '',
        'channels the DSM receiver has',
        ge=DSM_MIN_CHANNELS,
        le=DSM_MAX_CHANNELS,
    )
    arm_on_start: bool = Field(False, description='follow setpoints at once (simulated sessions)')
    allow_external_commands: bool = Field(
        True,
        description='accept requests on the arm service (a session sets false unless it '
        'allows a console)',
    )
    gait_source: str = Field(
        '',
        description="only follow gait ids '<gait_source>/...' ('' = any; a session sets its "
        'run id)',
    )
    setpoint_publisher: str = Field(
        'gait_generator',
        description="with gait_source: the node name (in this node's namespace) of the one "
        'setpoint source',
    )
    command_key_file: str = Field(
        '',
        description="the session's command key file (owner-only; swimmer_model.trust): follow "
        "only setpoints signed with it, whatever their gait id ('' = none: gait_source decides)",
    )
    failsafe_pose: Literal['neutral', 'hold'] = Field(
        FailsafePose.NEUTRAL.value,
        description="what the receiver holds when frames stop: 'neutral' or 'hold' (the last)",
    )
    failsafe_timeout: float = declared(
        DEFAULT_FAILSAFE_TIMEOUT,
        's',
        'time without frames after which the receiver holds its failsafe pose',
        ge=0.005,
        le=10.0,
    )


def neutral_frame(calibration: Calibration, values: Mapping[str, Any]) -> MultiFrame:
    """The frame the servo driver with these parameter `values` sends at neutral (its
    sub-protocol, RX number, channel count and power); ValueError for an unknown
    sub-protocol."""
    sub_protocol = values['sub_protocol']
    return MultiFrame(
        calibration.neutral_channels(),
        protocol=PROTOCOL_DSM,
        sub_protocol=parse_dsm_sub_protocol(
            int(sub_protocol) if sub_protocol.isdigit() else sub_protocol
        ),
        rx_num=values['rx_num'],
        option=dsm_option(values['dsm_channels']),
        low_power=values['low_power'],
    )
