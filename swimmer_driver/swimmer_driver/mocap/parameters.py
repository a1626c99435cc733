"""mocap_bridge's parameters, declared once: the node declares its ROS parameters from this
schema and a session's `nodes.mocap_bridge` section is checked against it. Pure."""

from typing import Literal

from pydantic import Field

from swimmer_driver.mocap.tracker import DEFAULT_MAX_YAW_RATE
from swimmer_model.config.schema import Strict, declared

INPUTS = ('natnet', 'pose_topics')


class MocapBridgeParams(Strict):
    """mocap_bridge: where the poses come from, how they are synchronised and smoothed."""

    robot_config: str = Field(
        '', description='robot YAML (geometry, base link, link and joint names)'
    )
    mocap_config: str = Field('', description='mocap YAML (rigid body name/id -> link, up axis)')
    input: Literal[INPUTS] = Field('natnet', description='mocap input')
    server_address: str = Field('127.0.0.1', description='natnet: the Motive host name or address')
    local_address: str = Field(
        '0.0.0.0', description='natnet: local interface address to receive on'
    )
    multicast_address: str = Field('', description="natnet: multicast group, '' for unicast")
    command_port: int = declared(1510, '', 'natnet: server command port', ge=1, le=65535)
    data_port: int = declared(1511, '', 'natnet: multicast data port', ge=1, le=65535)
    pose_topic_pattern: str = Field(
        '/vrpn_client_node/{name}/pose',
        description='pose_topics: PoseStamped topic of a rigid body ({name}: its name), z up',
    )
    sync_tolerance: float = declared(
        0.002, 's', 'pose_topics: poses this close in stamp are one frame', ge=0.0, le=0.1
    )
    sync_timeout: float = declared(
        0.05,
        's',
        'pose_topics: hand over an incomplete frame once poses this much newer arrive',
        ge=0.0,
        le=1.0,
    )
    smoothing_window: int = declared(
        25, 'frames', 'causal moving average; 1: raw values, least latency', ge=1, le=1000
    )
    max_yaw_rate: float = declared(
        DEFAULT_MAX_YAW_RATE,
        'rad/s',
        'a link turning faster between frames is untracked for that frame',
        ge=0.1,
        le=1000.0,
    )
    frame_id: str = Field('pool', description='frame of the published poses')
    diagnostics_period: float = declared(1.0, 's', 'diagnostics period', ge=0.1, le=60.0)
