"""replay's parameters, declared once: the node declares its ROS parameters (and --help)
from this schema. Pure."""

from pydantic import Field

from swimmer_model.config.schema import Strict, declared


class ReplayParams(Strict):
    """replay: the recording, what of it, how fast, and where to."""

    file: str = Field(
        '', description='recording to replay: an .mcap file or the name of a split one'
    )
    rate: float = declared(1.0, '', 'playback speed factor', ge=0.01, le=1000.0)
    loop: bool = Field(False, description='start over at the end, until stopped')
    start_offset: float = declared(
        0.0, 's', 'where to start, from the first message', ge=0.0, le=1e9
    )
    topics: list[str] = Field([''], description="recorded topics to replay, [''] = all")
    remap: list[str] = Field(
        [''], description="FROM:=TO renames of replayed topics, e.g. ['/a:=/replayed/a']"
    )
    clock_frequency: float = declared(
        100.0, 'Hz', 'rate of /clock, 0 = no /clock', ge=0.0, le=10000.0
    )
    wait_for_subscribers: int = declared(
        0,
        '',
        'before starting, wait until every replayed topic has this many subscribers',
        ge=0,
        le=1000,
    )
    delay: float = declared(
        0.0, 's', 'wait before the first message (after the subscribers)', ge=0.0, le=3600.0
    )
    qos_depth: int = declared(1000, '', 'publisher queue depth per topic', ge=1, le=100000)
    foxglove: bool = Field(False, description='serve the replayed topics to Foxglove too')
    foxglove_port: int = declared(8765, '', 'WebSocket port, 0 = any free port', ge=0, le=65535)
