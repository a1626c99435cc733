"""NatNet message ids, the message base class and the command-port messages."""

from __future__ import annotations

import ipaddress
import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar, TypeVar

from swimmer_driver.natnet.buffer import PackBuffer, ParseBuffer
from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.version import Version

SENDER_NAME_SIZE = 256  # bytes of the fixed name field of NatNet's sSender
SENDER_BLOCK_SIZE = SENDER_NAME_SIZE + 4 + 4  # sSender: name, application and NatNet versions


class MessageId(IntEnum):
    """Message ids (NatNetTypes.h; 11-14 as NatNetLib 3.x sends them, 100 as Motive does)."""

    CONNECT = 0
    SERVER_INFO = 1
    REQUEST = 2
    RESPONSE = 3
    REQUEST_MODEL_DEF = 4
    MODEL_DEF = 5
    REQUEST_FRAME_OF_DATA = 6
    FRAME_OF_DATA = 7
    MESSAGE_STRING = 8
    DISCONNECT = 9
    KEEP_ALIVE = 10
    DISCONNECT_BY_TIMEOUT = 11
    ECHO_REQUEST = 12
    ECHO_RESPONSE = 13
    DISCOVERY = 14
    UNRECOGNIZED_REQUEST = 100


M = TypeVar('M', bound='Message')


class Message:
    """A NatNet message: `deserialize(payload, version)` and `serialize(version) -> payload`.

    Subclasses implement `read` and `write` on buffers; the payload excludes the 4-byte
    packet header (see `packet.py`).
    """

    __slots__ = ()
    MESSAGE_ID: ClassVar[MessageId]

    @classmethod
    def read(cls: type[M], buf: ParseBuffer, version: Version) -> M:
        raise NotImplementedError

    def write(self, out: PackBuffer, version: Version) -> None:
        raise NotImplementedError

    @classmethod
    def decode(cls: type[M], buf: ParseBuffer, version: Version) -> M:
        """Read the message and check that it fills the rest of `buf`."""
        message = cls.read(buf, version)
        buf.expect_end(cls.__name__)
        return message

    @classmethod
    def deserialize(cls: type[M], data: bytes, version: Version) -> M:
        """Decode a payload; NatNetError if it is truncated or corrupt."""
        return cls.decode(ParseBuffer(data), version)

    def serialize(self, version: Version) -> bytes:
        """Encode the payload; NatNetError if a field does not fit its wire type."""
        out = PackBuffer()
        try:
            self.write(out, version)
        except NatNetError:
            raise
        except (struct.error, ValueError, OverflowError) as err:
            raise NatNetError(f'cannot encode {type(self).__name__}: {err}') from err
        return out.getvalue()


@dataclass(frozen=True)
class Connect(Message):
    """NAT_CONNECT: a client introduces itself (sSender: name, app and NatNet versions).

    NatNet 4 clients append connection options (subscribed-data-only flag and the requested
    bitstream version); `bitstream_version` is None when they are absent. Bytes after them
    (the 4.x SDK pads) are ignored. A payload shorter than the sender block is a NatNet 3.x
    "Ping": its text becomes `name`, the versions stay 0.
    """

    MESSAGE_ID: ClassVar[MessageId] = MessageId.CONNECT
    name: str = 'NatNetLib'
    app_version: Version = Version(0)
    natnet_version: Version = Version(0)
    subscribed_data_only: bool = False
    bitstream_version: Version | None = None

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> Connect:
        if buf.remaining < SENDER_BLOCK_SIZE:
            # NatNet 3.x clients (and PyPI natnet) send only the text "Ping" and its NUL.
            return cls(buf.fixed_string(buf.remaining, 'client ping'))
        name = buf.fixed_string(SENDER_NAME_SIZE, 'client name')
        app_version = Version.read(buf, 'client version')
        natnet_version = Version.read(buf, 'client NatNet version')
        subscribed, bitstream = False, None
        if buf.remaining >= 5:
            subscribed = buf.bool8('subscribed-data-only flag')
            bitstream = Version.read(buf, 'requested bitstream version')
        buf.raw(buf.remaining, 'connect padding')
        return cls(name, app_version, natnet_version, subscribed, bitstream)

    def write(self, out: PackBuffer, version: Version) -> None:
        out.fixed_string(self.name, SENDER_NAME_SIZE)
        self.app_version.write(out)
        self.natnet_version.write(out)
        if self.bitstream_version is not None:
            out.bool8(self.subscribed_data_only)
            self.bitstream_version.write(out)


@dataclass(frozen=True)
class Discovery(Connect):
    """NAT_DISCOVERY: a client's broadcast looking for servers; same payload as NAT_CONNECT."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.DISCOVERY


@dataclass(frozen=True)
class ServerInfo(Message):
    """NAT_SERVERINFO (sServerDescription on the wire): who the server is and how it streams.

    `clock_frequency_hz` is the rate of the tick stamps in frames (camera mid-exposure,
    data received, transmit); `natnet_version` is the bitstream version frames use.
    """

    MESSAGE_ID: ClassVar[MessageId] = MessageId.SERVER_INFO
    app_name: str
    app_version: Version
    natnet_version: Version
    clock_frequency_hz: int
    data_port: int
    multicast: bool
    multicast_group: str

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> ServerInfo:
        return cls(
            app_name=buf.fixed_string(SENDER_NAME_SIZE, 'server application name'),
            app_version=Version.read(buf, 'server application version'),
            natnet_version=Version.read(buf, 'server NatNet version'),
            clock_frequency_hz=buf.uint64('high-resolution clock frequency'),
            data_port=buf.uint16('data port'),
            multicast=buf.bool8('multicast flag'),
            multicast_group=str(ipaddress.IPv4Address(buf.raw(4, 'multicast group'))),
        )

    def write(self, out: PackBuffer, version: Version) -> None:
        out.fixed_string(self.app_name, SENDER_NAME_SIZE)
        self.app_version.write(out)
        self.natnet_version.write(out)
        out.uint64(self.clock_frequency_hz)
        out.uint16(self.data_port)
        out.bool8(self.multicast)
        out.raw(ipaddress.IPv4Address(self.multicast_group).packed)


class _Empty(Message):
    """A message without payload (NUL bytes are tolerated: clients built on the SDK's
    samples, PyPI natnet among them, send an empty string, its NUL counted in the size)."""

    __slots__ = ()

    @classmethod
    def read(cls: type[M], buf: ParseBuffer, version: Version) -> M:
        offset = buf.offset
        if buf.raw(buf.remaining, f'{cls.__name__} padding').strip(b'\0'):
            raise NatNetError(f'{cls.__name__} carries a payload at offset {offset}')
        return cls()

    def write(self, out: PackBuffer, version: Version) -> None:
        pass


@dataclass(frozen=True)
class RequestModelDef(_Empty):
    """NAT_REQUEST_MODELDEF: ask for the data descriptions (answered by NAT_MODELDEF)."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.REQUEST_MODEL_DEF


@dataclass(frozen=True)
class RequestFrameOfData(_Empty):
    """NAT_REQUEST_FRAMEOFDATA: ask for the latest frame on the command port."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.REQUEST_FRAME_OF_DATA


@dataclass(frozen=True)
class KeepAlive(_Empty):
    """NAT_KEEPALIVE: a unicast client is still listening."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.KEEP_ALIVE


@dataclass(frozen=True)
class Disconnect(_Empty):
    """NAT_DISCONNECT: a client leaves."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.DISCONNECT


@dataclass(frozen=True)
class EchoRequest(Message):
    """NAT_ECHOREQUEST: a clock-sync probe carrying the client's timestamp (ticks)."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.ECHO_REQUEST
    timestamp: int

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> EchoRequest:
        return cls(buf.uint64('echo request timestamp'))

    def write(self, out: PackBuffer, version: Version) -> None:
        out.uint64(self.timestamp)


@dataclass(frozen=True)
class EchoResponse(Message):
    """NAT_ECHORESPONSE: the client's timestamp echoed with the server's receive time (ticks)."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.ECHO_RESPONSE
    request_timestamp: int
    received_timestamp: int

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> EchoResponse:
        return cls(buf.uint64('echoed timestamp'), buf.uint64('server receive timestamp'))

    def write(self, out: PackBuffer, version: Version) -> None:
        out.uint64(self.request_timestamp)
        out.uint64(self.received_timestamp)


@dataclass(frozen=True)
class Request(Message):
    """NAT_REQUEST: a text command such as 'FrameRate' (answered by NAT_RESPONSE)."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.REQUEST
    command: str

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> Request:
        return cls(buf.cstring('request command'))

    def write(self, out: PackBuffer, version: Version) -> None:
        out.cstring(self.command)


@dataclass(frozen=True)
class Response(Message):
    """NAT_RESPONSE: the answer to a request, as raw bytes (an int32, a float32 or a string)."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.RESPONSE
    payload: bytes = b''

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> Response:
        return cls(buf.raw(buf.remaining, 'response'))

    def write(self, out: PackBuffer, version: Version) -> None:
        out.raw(self.payload)


@dataclass(frozen=True)
class UnrecognizedRequest(Response):
    """NAT_UNRECOGNIZED_REQUEST: the server did not understand a request (payload opaque)."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.UNRECOGNIZED_REQUEST


@dataclass(frozen=True)
class MessageString(Message):
    """NAT_MESSAGESTRING: a text message from the server."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.MESSAGE_STRING
    text: str

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> MessageString:
        return cls(buf.cstring('message string'))

    def write(self, out: PackBuffer, version: Version) -> None:
        out.cstring(self.text)
