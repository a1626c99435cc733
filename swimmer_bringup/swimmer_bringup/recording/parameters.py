"""recorder's parameters, declared once: the node declares its ROS parameters from this
schema and a session's `nodes.recorder` section is checked against it. Pure."""

from typing import Literal

from pydantic import Field

from swimmer_model.config.schema import Strict, declared


class RecorderParams(Strict):
    """recorder: the MCAP file, what goes in it, chunking and splitting."""

    output: str = Field(
        '',
        description="recording file, e.g. run/session.mcap ('' = recording_<date>_<time>.mcap "
        'here); split, its parts are NAME_0.mcap, NAME_1.mcap, ... instead; never overwritten',
    )
    run_id: str = Field('', description="the session's run id, stored in metadata 'run'")
    topics: list[str] = Field(
        [], description="topics to record, [''] = every topic, joined as it appears"
    )
    session_file: str = Field(
        '', description="session description YAML, stored as metadata 'session'"
    )
    robot_config: str = Field('', description="robot config YAML, stored as metadata 'robot'")
    preflight_file: str = Field(
        '',
        description='preflight results YAML (swimmer_bringup.preflight), stored as metadata '
        "'preflight'",
    )
    servo_config: str = Field('', description="servo calibration YAML, metadata 'servos'")
    mocap_config: str = Field('', description="mocap config YAML, metadata 'mocap'")
    config_wait: float = declared(
        1.0,
        's',
        'to wait for the running nodes to tell the configs when no robot_config is given '
        '(0 = do not ask)',
        ge=0.0,
        le=30.0,
    )
    chunk_size: int = declared(256 * 1024, 'bytes', 'of messages per chunk', ge=1024, le=64 * 2**20)
    chunk_duration: float = declared(
        1.0, 's', 'a chunk stays open at most: what SIGKILL can lose', ge=0.01, le=3600.0
    )
    compression: Literal['zstd', 'lz4', 'none'] = Field('zstd', description='chunk compression')
    split_size_mb: float = declared(
        0.0, 'MB', 'start a new part after this many MB (1e6 bytes), 0 = never', ge=0.0, le=1e6
    )
    split_duration: float = declared(
        0.0, 's', 'start a new part after this long, 0 = never', ge=0.0, le=1e6
    )
    qos_depth: int = declared(1000, '', 'subscription queue depth per topic', ge=1, le=100000)
    discovery_period: float = declared(
        0.2, 's', 'between scans of the graph for new topics', ge=0.01, le=60.0
    )
    diagnostics_period: float = declared(
        1.0, 's', 'between /diagnostics reports', ge=0.05, le=3600.0
    )
