"""MULTI serial protocol codec: the 26-byte frames a PC sends to a multiprotocol RF module.

Frame layout (100000 baud, 8 data bits, even parity, 2 stop bits):

    byte 0      header 0x55
    byte 1      protocol number (bits 0..4) | range check 0x20 | autobind 0x40 | bind 0x80
    byte 2      RX number (bits 0..3) | sub-protocol (bits 4..6) | low power 0x80
    byte 3      option, a signed byte (-128..127); for DSM the number of channels
    bytes 4..25 16 channels of 11 bits (0..2047), concatenated least significant bit first
                (channel 0 in the lowest bits of byte 4), as in SBUS

Channel values: 204 = -100 %, 1024 = 0 %, 1843 = +100 % (0 and 2047 are -/+125 %).

Scope: this stack uses the header 0x55 only, as swimmer_driver/doc/protocols.md defines it. The
module's firmware also accepts 0x54 (protocol numbers 32..63) and 0x56 / 0x57 (failsafe frames); we
never send them, and the decoder treats them as bytes outside a frame. Protocol numbers are
therefore 1..31 (0 is reserved).

The protocol has no checksum: a decoder cannot tell a header from a channel byte of value
0x55. `MultiStreamDecoder` trusts a frame that directly follows an accepted one; after a
loss of sync it confirms a candidate by the header of the next frame when that is already
buffered.
"""

from __future__ import annotations

import dataclasses
import enum
import operator
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

BAUDRATE = 100_000
"""Serial speed [bit/s]; 8 data bits, even parity, 2 stop bits."""
FRAME_LENGTH = 26
"""Bytes per frame."""
HEADER = 0x55
"""First byte of every frame this stack sends (channel data, protocol number 0..31)."""
FRAME_PERIOD = 0.011
"""Default time between frames [s]: one serial frame per 11 ms DSMX RF packet."""

CHANNEL_COUNT = 16
CHANNEL_BITS = 11
CHANNEL_MIN = 0
CHANNEL_MAX = (1 << CHANNEL_BITS) - 1
CHANNEL_MINUS_100 = 204
"""Channel value of -100 %."""
CHANNEL_CENTER = 1024
"""Channel value of 0 %."""
CHANNEL_PLUS_100 = 1843
"""Channel value of +100 %."""

_HEADER_BYTES = 4
_CHANNEL_BYTES = FRAME_LENGTH - _HEADER_BYTES  # 22 bytes = 16 * 11 bits

BIND_BIT = 0x80
AUTOBIND_BIT = 0x40
RANGE_CHECK_BIT = 0x20
PROTOCOL_MASK = 0x1F
PROTOCOL_RESERVED = 0
LOW_POWER_BIT = 0x80
SUB_PROTOCOL_SHIFT = 4
SUB_PROTOCOL_MASK = 0x07
RX_NUM_MASK = 0x0F
OPTION_MIN = -128
OPTION_MAX = 127

PROTOCOL_DSM = 6
"""Protocol number of Spektrum DSM2/DSMX (CYRF6936 RF chip)."""


class DsmSubProtocol(enum.IntEnum):
    """DSM sub-protocols as numbered by current module firmware."""

    DSM2_1F = 0
    DSM2_2F = 1
    DSMX_1F = 2
    DSMX_2F = 3
    AUTO = 4


class DsmSubProtocolLegacy(enum.IntEnum):
    """DSM sub-protocols as numbered by older module firmware."""

    DSM2 = 0
    DSMX = 1


DEFAULT_DSM_SUB_PROTOCOL = DsmSubProtocol.DSMX_2F
_LEGACY_PREFIX = 'LEGACY_'

DSM_OPTION_MAX_THROW = 0x80
"""DSM option flag (current firmware): extended servo throw."""
DSM_OPTION_SERVO_11MS = 0x40
"""DSM option flag (current firmware): 11 ms servo refresh instead of 22 ms."""
DSM_MIN_CHANNELS = 3
DSM_MAX_CHANNELS = 12
DSM_DEFAULT_CHANNELS = 6
"""The prototypes' receiver (OrangeRx R615X) has 6 outputs; 6 is also what older firmware
falls back to for an invalid option, so the default means the same to every firmware."""


def dsm_option(
    channels: int = DSM_DEFAULT_CHANNELS, *, max_throw: bool = False, servo_11ms: bool = False
) -> int:
    """Option byte for DSM: channel count (3..12) and flags, as the signed value the frame holds."""
    if not DSM_MIN_CHANNELS <= channels <= DSM_MAX_CHANNELS:
        raise ValueError(
            f'DSM channel count must be {DSM_MIN_CHANNELS}..{DSM_MAX_CHANNELS}, got {channels}'
        )
    raw = channels | (DSM_OPTION_MAX_THROW if max_throw else 0)
    raw |= DSM_OPTION_SERVO_11MS if servo_11ms else 0
    return raw - 256 if raw > OPTION_MAX else raw


def parse_dsm_sub_protocol(value: str | int) -> int:
    """DSM sub-protocol number from a parameter: an int 0..7, a `DsmSubProtocol` name
    ("DSMX_2F", "AUTO", ...) or an older-firmware name prefixed "LEGACY_" ("LEGACY_DSMX").

    The prefix is required because "DSMX" means 1 to old firmware but 1 is DSM2_2F to new.
    """
    if isinstance(value, bool):
        raise TypeError('DSM sub-protocol must be a name or an int, not a bool')
    if isinstance(value, int):
        if not 0 <= value <= SUB_PROTOCOL_MASK:
            raise ValueError(f'sub-protocol must be 0..{SUB_PROTOCOL_MASK}, got {value}')
        return value
    name = value.strip().upper()
    if name.startswith(_LEGACY_PREFIX):
        members = DsmSubProtocolLegacy.__members__
        key = name[len(_LEGACY_PREFIX) :]
    else:
        members = DsmSubProtocol.__members__
        key = name
    if key not in members:
        valid = list(DsmSubProtocol.__members__) + [
            _LEGACY_PREFIX + n for n in DsmSubProtocolLegacy.__members__
        ]
        raise ValueError(f'unknown DSM sub-protocol {value!r}; valid: {", ".join(valid)}')
    return int(members[key])


class RejectReason(enum.StrEnum):
    """Why a frame was refused (decoding) or could not be built (encoding)."""

    LENGTH = 'length'  # not 26 bytes
    HEADER = 'header'  # first byte is not 0x55
    PROTOCOL = 'protocol'  # protocol number reserved (0) or not encodable with 0x55
    MISALIGNED = 'misaligned'  # after a loss of sync, not followed by the next header
    CHANNEL_COUNT = 'channel_count'  # not 16 channels
    CHANNEL_VALUE = 'channel_value'  # not an integer 0..2047
    CHANNEL_LIMIT = 'channel_limit'  # outside the calibrated limits of that channel
    FIELD = 'field'  # sub-protocol, RX number or option out of range


class MultiFrameError(ValueError):
    """A frame that cannot be decoded or encoded; `reason` says why."""

    def __init__(self, reason: RejectReason, message: str) -> None:
        super().__init__(f'{reason.value}: {message}')
        self.reason = reason


def _check_field(name: str, value: int, low: int, high: int) -> None:
    if not low <= value <= high:
        raise MultiFrameError(RejectReason.FIELD, f'{name} must be {low}..{high}, got {value}')


def _as_channels(channels: Iterable[int]) -> tuple[int, ...]:
    try:
        values = tuple(operator.index(c) for c in channels)
    except TypeError as exc:
        raise MultiFrameError(
            RejectReason.CHANNEL_VALUE, f'channels must be integers: {exc}'
        ) from exc
    if len(values) != CHANNEL_COUNT:
        raise MultiFrameError(
            RejectReason.CHANNEL_COUNT, f'need {CHANNEL_COUNT} channels, got {len(values)}'
        )
    for i, value in enumerate(values):
        if not CHANNEL_MIN <= value <= CHANNEL_MAX:
            raise MultiFrameError(
                RejectReason.CHANNEL_VALUE,
                f'channel {i} = {value} outside {CHANNEL_MIN}..{CHANNEL_MAX}',
            )
    return values


@dataclass(frozen=True)
class MultiFrame:
    """One MULTI frame, validated on construction (raises `MultiFrameError`)."""

    channels: tuple[int, ...]
    protocol: int = PROTOCOL_DSM
    sub_protocol: int = DEFAULT_DSM_SUB_PROTOCOL
    rx_num: int = 0
    option: int = DSM_DEFAULT_CHANNELS
    low_power: bool = False
    bind: bool = False
    range_check: bool = False
    autobind: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, 'channels', _as_channels(self.channels))
        if not PROTOCOL_RESERVED < self.protocol <= PROTOCOL_MASK:
            raise MultiFrameError(
                RejectReason.PROTOCOL,
                f'protocol must be 1..{PROTOCOL_MASK} with header 0x{HEADER:02X}, '
                f'got {self.protocol}',
            )
        _check_field('sub_protocol', self.sub_protocol, 0, SUB_PROTOCOL_MASK)
        _check_field('rx_num', self.rx_num, 0, RX_NUM_MASK)
        _check_field('option', self.option, OPTION_MIN, OPTION_MAX)

    def with_channels(self, channels: Iterable[int]) -> MultiFrame:
        """The same settings with other channel values."""
        return dataclasses.replace(self, channels=tuple(channels))


ChannelLimits = Sequence[tuple[int, int]]
"""Per-channel inclusive (low, high) channel values, one pair for each of the 16 channels."""


def _check_limits(channels: tuple[int, ...], limits: ChannelLimits) -> None:
    if len(limits) != CHANNEL_COUNT:
        raise ValueError(f'need {CHANNEL_COUNT} channel limits, got {len(limits)}')
    for i, (value, (low, high)) in enumerate(zip(channels, limits, strict=True)):
        if not low <= value <= high:
            raise MultiFrameError(
                RejectReason.CHANNEL_LIMIT,
                f'channel {i} = {value} outside its calibrated limits {low}..{high}',
            )


def encode_frame(frame: MultiFrame, channel_limits: ChannelLimits | None = None) -> bytes:
    """The 26 bytes of `frame`; with `channel_limits`, refuse channels outside them."""
    if channel_limits is not None:
        _check_limits(frame.channels, channel_limits)
    flags = (
        (BIND_BIT if frame.bind else 0)
        | (AUTOBIND_BIT if frame.autobind else 0)
        | (RANGE_CHECK_BIT if frame.range_check else 0)
    )
    packed = 0
    for i, value in enumerate(frame.channels):
        packed |= value << (CHANNEL_BITS * i)
    head = bytes(
        (
            HEADER,
            frame.protocol | flags,
            frame.rx_num
            | (frame.sub_protocol << SUB_PROTOCOL_SHIFT)
            | (LOW_POWER_BIT if frame.low_power else 0),
            frame.option & 0xFF,
        )
    )
    return head + packed.to_bytes(_CHANNEL_BYTES, 'little')


def decode_frame(data: bytes | bytearray | memoryview) -> MultiFrame:
    """Parse one 26-byte frame; raises `MultiFrameError` with the reason it is malformed."""
    if len(data) != FRAME_LENGTH:
        raise MultiFrameError(
            RejectReason.LENGTH, f'a frame is {FRAME_LENGTH} bytes, got {len(data)}'
        )
    if data[0] != HEADER:
        raise MultiFrameError(
            RejectReason.HEADER, f'header must be 0x{HEADER:02X}, got 0x{data[0]:02X}'
        )
    protocol = data[1] & PROTOCOL_MASK
    if protocol == PROTOCOL_RESERVED:
        raise MultiFrameError(RejectReason.PROTOCOL, 'protocol number 0 is reserved')
    packed = int.from_bytes(data[_HEADER_BYTES:], 'little')
    channels = tuple((packed >> (CHANNEL_BITS * i)) & CHANNEL_MAX for i in range(CHANNEL_COUNT))
    option = data[3] - 256 if data[3] > OPTION_MAX else data[3]
    return MultiFrame(
        channels=channels,
        protocol=protocol,
        sub_protocol=(data[2] >> SUB_PROTOCOL_SHIFT) & SUB_PROTOCOL_MASK,
        rx_num=data[2] & RX_NUM_MASK,
        option=option,
        low_power=bool(data[2] & LOW_POWER_BIT),
        bind=bool(data[1] & BIND_BIT),
        range_check=bool(data[1] & RANGE_CHECK_BIT),
        autobind=bool(data[1] & AUTOBIND_BIT),
    )


class MultiStreamDecoder:
    """Cuts a byte stream into frames: feed bytes as they arrive, get the complete frames.

    Bytes before a header are skipped (`skipped_bytes`); refused candidates are counted by
    reason in `rejected`, and the search resumes one byte after the refused header.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._in_sync = False
        self.frames = 0
        self.skipped_bytes = 0
        self.rejected: Counter[RejectReason] = Counter()

    def feed(self, data: bytes | bytearray | memoryview) -> list[MultiFrame]:
        """Append `data` and return the frames completed by it, in order."""
        buffer = self._buffer
        buffer.extend(data)
        frames: list[MultiFrame] = []
        while True:
            start = buffer.find(HEADER)
            if start < 0:
                if buffer:
                    self._skip(len(buffer))
                break
            if start:
                self._skip(start)
            if len(buffer) < FRAME_LENGTH:
                break
            if not self._in_sync and len(buffer) > FRAME_LENGTH and buffer[FRAME_LENGTH] != HEADER:
                self._reject(RejectReason.MISALIGNED)
                continue
            try:
                frame = decode_frame(buffer[:FRAME_LENGTH])
            except MultiFrameError as exc:
                self._reject(exc.reason)
                continue
            del buffer[:FRAME_LENGTH]
            self._in_sync = True
            self.frames += 1
            frames.append(frame)
        return frames

    def _skip(self, count: int) -> None:
        del self._buffer[:count]
        self.skipped_bytes += count
        self._in_sync = False

    def _reject(self, reason: RejectReason) -> None:
        self.rejected[reason] += 1
        del self._buffer[:1]
        self._in_sync = False
