"""NatNet (OptiTrack Motive streaming) without ROS: codec, client and a simulated server.

Decodes and encodes NatNet 3.0 and 3.1 (Motive 2.x) and 4.0 to 4.2 (Motive 3.x; 4.2's
rigid-body descriptions carry an orientation): server info, model definitions, frames of data
and the command-port messages. A version past those is refused by name (`layout_of`). The
bitstream version is always a parameter; every read is bounds-checked and every truncated or
corrupt packet raises `NatNetError` (a ValueError) saying what was being read at which offset.

Receiving frames (from a ROS node's thread)::

    client = NatNetClient(ClientConfig(server_address="192.168.0.106", multicast=True))
    client.connect(timeout=5.0)                      # NAT_CONNECT, NAT_REQUEST_MODELDEF
    names = client.model_definitions.rigid_body_names()   # {id: name}
    while running:
        for frame in client.poll(timeout=0.1):       # list[Frame], never raises on bad data
            for body in frame.rigid_bodies:
                body.id, body.position, body.orientation   # m, (qx, qy, qz, qw); Motive Y-up
                body.mean_error, body.tracking_valid
            frame.frame_number, frame.timestamp            # Motive's frame count and time (s)
            frame.system_latency(client.server_info.clock_frequency_hz)   # s, exposure->send
    client.stats                                     # packets, frames, decode_errors, ...

`client.model_definitions` and `client.server_info` are replaced (new objects) whenever the
client re-handshakes or Motive reports a changed model list.

Streaming simulated poses::

    server = NatNetServer([RigidBodyDescription("link1", 1)], poses, ServerConfig(rate_hz=100))
    server.start()   # poses(frame_number, timestamp) -> [RigidBody(1, (x, y, z), (qx, qy, qz, qw))]

Encoding and decoding single packets: `encode_packet(message, version)` and
`decode_packet(data, version)`; each message class also has `deserialize(payload, version)`
and `serialize(version)`.
"""

from swimmer_driver.natnet.client import ClientConfig, ClientState, ClientStats, NatNetClient
from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.frame import (
    AnalogData,
    Asset,
    Frame,
    LabeledMarker,
    MarkerSet,
    RigidBody,
    Skeleton,
    Timecode,
)
from swimmer_driver.natnet.messages import (
    Connect,
    Disconnect,
    Discovery,
    EchoRequest,
    EchoResponse,
    KeepAlive,
    Message,
    MessageId,
    MessageString,
    Request,
    RequestFrameOfData,
    RequestModelDef,
    Response,
    ServerInfo,
    UnrecognizedRequest,
)
from swimmer_driver.natnet.model_def import (
    AssetDescription,
    CameraDescription,
    DataType,
    DeviceDescription,
    ForcePlateDescription,
    MarkerDescription,
    MarkerSetDescription,
    ModelDefinitions,
    RigidBodyDescription,
    RigidBodyMarker,
    SkeletonDescription,
    UnknownDescription,
)
from swimmer_driver.natnet.packet import decode_packet, encode_packet, peek_message_id
from swimmer_driver.natnet.server import NatNetServer, ServerConfig, ServerStats
from swimmer_driver.natnet.sockets import (
    DEFAULT_COMMAND_PORT,
    DEFAULT_DATA_PORT,
    DEFAULT_MULTICAST_GROUP,
)
from swimmer_driver.natnet.version import SUPPORTED_VERSIONS, Version

__all__ = [
    'AnalogData',
    'Asset',
    'AssetDescription',
    'CameraDescription',
    'ClientConfig',
    'ClientState',
    'ClientStats',
    'Connect',
    'DEFAULT_COMMAND_PORT',
    'DEFAULT_DATA_PORT',
    'DEFAULT_MULTICAST_GROUP',
    'DataType',
    'DeviceDescription',
    'Disconnect',
    'Discovery',
    'EchoRequest',
    'EchoResponse',
    'ForcePlateDescription',
    'Frame',
    'KeepAlive',
    'LabeledMarker',
    'MarkerDescription',
    'MarkerSet',
    'MarkerSetDescription',
    'Message',
    'MessageId',
    'MessageString',
    'ModelDefinitions',
    'NatNetClient',
    'NatNetError',
    'NatNetServer',
    'Request',
    'RequestFrameOfData',
    'RequestModelDef',
    'Response',
    'RigidBody',
    'RigidBodyDescription',
    'RigidBodyMarker',
    'SUPPORTED_VERSIONS',
    'ServerConfig',
    'ServerInfo',
    'ServerStats',
    'Skeleton',
    'SkeletonDescription',
    'Timecode',
    'UnknownDescription',
    'UnrecognizedRequest',
    'Version',
    'decode_packet',
    'encode_packet',
    'peek_message_id',
]
