"""Whole NatNet packets: a 4-byte header (uint16 message id, uint16 payload size) and the
payload of one message."""

from __future__ import annotations

import struct

from swimmer_driver.natnet.buffer import ParseBuffer
from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.frame import Frame
from swimmer_driver.natnet.messages import (
    Connect,
    Disconnect,
    Discovery,
    EchoRequest,
    EchoResponse,
    KeepAlive,
    Message,
    MessageString,
    Request,
    RequestFrameOfData,
    RequestModelDef,
    Response,
    ServerInfo,
    UnrecognizedRequest,
)
from swimmer_driver.natnet.model_def import ModelDefinitions
from swimmer_driver.natnet.version import Version

HEADER = struct.Struct('<HH')
MAX_PAYLOAD = 0xFFFF  # the header's size field is 16 bits

MESSAGE_TYPES: dict[int, type[Message]] = {
    cls.MESSAGE_ID: cls
    for cls in (
        Connect,
        ServerInfo,
        Request,
        Response,
        RequestModelDef,
        ModelDefinitions,
        RequestFrameOfData,
        Frame,
        MessageString,
        Disconnect,
        KeepAlive,
        EchoRequest,
        EchoResponse,
        Discovery,
        UnrecognizedRequest,
    )
}


def encode_packet(message: Message, version: Version) -> bytes:
    """Header plus payload of `message` in bitstream `version`; NatNetError if it cannot be."""
    payload = message.serialize(version)
    if len(payload) > MAX_PAYLOAD:
        raise NatNetError(
            f'{type(message).__name__} payload of {len(payload)} bytes exceeds '
            f'the {MAX_PAYLOAD}-byte limit of the packet header'
        )
    return HEADER.pack(message.MESSAGE_ID, len(payload)) + payload


def decode_packet(data: bytes, version: Version) -> Message:
    """Decode one datagram; NatNetError if it is truncated, corrupt or of an unknown id."""
    buf = ParseBuffer(data)
    message_id, size = buf.unpack(HEADER, 'packet header')
    if size != buf.remaining:
        raise NatNetError(
            f'packet header at offset 0 declares {size} payload bytes, '
            f'the datagram carries {buf.remaining}'
        )
    cls = MESSAGE_TYPES.get(message_id)
    if cls is None:
        raise NatNetError(f'unknown message id {message_id} at offset 0')
    return cls.decode(buf, version)


def peek_message_id(data: bytes) -> int | None:
    """The message id of a datagram, or None if it is shorter than a header."""
    return HEADER.unpack_from(data)[0] if len(data) >= HEADER.size else None


def trim_trailing_nuls(data: bytes) -> bytes:
    """The datagram without NUL bytes after its declared payload (the NatNet SDK's sample
    clients append a NUL to every request, even one whose header declares no payload);
    anything else is returned as it is, for `decode_packet` to judge."""
    if len(data) < HEADER.size:
        return data
    end = HEADER.size + HEADER.unpack_from(data)[1]
    if end < len(data) and not data[end:].strip(b'\0'):
        return data[:end]
    return data
