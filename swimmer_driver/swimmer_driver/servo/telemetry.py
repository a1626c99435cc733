"""MULTI telemetry: what a multiprotocol module sends back on its serial line.

A module built with serial telemetry answers the PC with messages

    byte 0, 1   'M' 'P'
    byte 2      type (1 status, 4 DSM telemetry, 5 DSM bind response, ...)
    byte 3      payload length
    bytes 4..   payload

The status payload (5 bytes, 24 in firmware that also sends protocol names) starts with a
flags byte (input signal seen, serial mode, protocol valid, binding in progress, waiting
for bind) and the firmware version (major, minor, revision, patch). A DSM receiver answers
a bind with its bind response, which the module relays as 10 bytes of type 5. Modules
without telemetry send nothing; the decoder skips any byte outside a message.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

HEADER = b'MP'
_HEAD_LENGTH = 4
DSM_BIND_RESPONSE_LENGTH = 10
STATUS_LENGTH = 5
MAX_PAYLOAD = 64
"""Longer payloads are no message of this protocol: the decoder resynchronises."""
FIRMWARE_VERSION = (1, 3, 3, 20)
"""What the simulated module reports as its firmware version."""


class TelemetryType(enum.IntEnum):
    STATUS = 1
    DSM = 4
    DSM_BIND = 5


class StatusFlags(enum.IntFlag):
    INPUT_SIGNAL = 0x01
    SERIAL_MODE = 0x02
    PROTOCOL_VALID = 0x04
    BINDING = 0x08
    WAIT_BIND = 0x10


@dataclass(frozen=True)
class Telemetry:
    """One message: its type number and payload."""

    kind: int
    payload: bytes

    @property
    def status(self) -> StatusFlags | None:
        """The flags of a status message, else None."""
        if self.kind != TelemetryType.STATUS or not self.payload:
            return None
        return StatusFlags(self.payload[0] & 0x1F)


def encode_telemetry(kind: int, payload: bytes) -> bytes:
    """The bytes of one telemetry message."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f'telemetry payload of {len(payload)} bytes > {MAX_PAYLOAD}')
    return HEADER + bytes((int(kind), len(payload))) + payload


def status_payload(flags: StatusFlags, version: tuple[int, ...] = FIRMWARE_VERSION) -> bytes:
    """A status payload: flags and firmware version."""
    return bytes((int(flags), *version))


class TelemetryDecoder:
    """Cuts the module's byte stream into messages; bytes outside messages are counted."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[Telemetry]:
        buffer = self._buffer
        buffer.extend(data)
        messages = []
        while True:
            start = buffer.find(HEADER)
            if start < 0:
                keep = 1 if buffer.endswith(HEADER[:1]) else 0
                self._skip(len(buffer) - keep)
                return messages
            self._skip(start)
            if len(buffer) < _HEAD_LENGTH:
                return messages
            length = buffer[3]
            if length > MAX_PAYLOAD:
                self._skip(1)
                continue
            if len(buffer) < _HEAD_LENGTH + length:
                return messages
            messages.append(Telemetry(buffer[2], bytes(buffer[4 : 4 + length])))
            del buffer[: _HEAD_LENGTH + length]

    def _skip(self, count: int) -> None:
        if count:
            del self._buffer[:count]
            self.skipped_bytes += count
