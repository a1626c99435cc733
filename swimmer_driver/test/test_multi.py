"""MULTI codec: byte vectors built by hand from the protocol description, round trips, stream."""

import random

import pytest

from swimmer_driver.servo.multi import (
    CHANNEL_CENTER,
    CHANNEL_COUNT,
    FRAME_LENGTH,
    HEADER,
    DsmSubProtocol,
    DsmSubProtocolLegacy,
    MultiFrame,
    MultiFrameError,
    MultiStreamDecoder,
    RejectReason,
    decode_frame,
    dsm_option,
    encode_frame,
    parse_dsm_sub_protocol,
)

CENTER = (CHANNEL_CENTER,) * CHANNEL_COUNT
# 1024 = bit 10 of each 11-bit field; channel i's bit 10 is stream bit 11*i + 10. Eight
# channels span 88 bits = 11 bytes, so the channel bytes are this pattern twice.
CENTER_PATTERN = bytes([0x00, 0x04, 0x20, 0x00, 0x01, 0x08, 0x40, 0x00, 0x02, 0x10, 0x80])


def one_channel(index: int, value: int) -> tuple[int, ...]:
    channels = [0] * CHANNEL_COUNT
    channels[index] = value
    return tuple(channels)


def test_dsm_sub_protocol_numbers():
    assert [(m.name, m.value) for m in DsmSubProtocol] == [
        ('DSM2_1F', 0),
        ('DSM2_2F', 1),
        ('DSMX_1F', 2),
        ('DSMX_2F', 3),
        ('AUTO', 4),
    ]
    assert [(m.name, m.value) for m in DsmSubProtocolLegacy] == [('DSM2', 0), ('DSMX', 1)]
    assert MultiFrame(CENTER).sub_protocol == 3  # default DSMX_2F
    assert MultiFrame(CENTER).protocol == 6


def test_center_frame_known_bytes():
    expected = bytes([0x55, 0x06, 0x30, 0x06]) + CENTER_PATTERN * 2
    frame = MultiFrame(CENTER)
    assert encode_frame(frame) == expected
    assert decode_frame(expected) == frame
    low_power = MultiFrame(one_channel(0, 5), low_power=True)
    assert low_power.with_channels(CENTER) == MultiFrame(CENTER, low_power=True)


@pytest.mark.parametrize(
    ('index', 'value', 'expected'),
    [
        (0, 2047, {4: 0xFF, 5: 0x07}),  # bits 0..10
        (1, 1, {5: 0x08}),  # bit 11 = byte 1 of the channel data, bit 3
        (2, 0x7FF, {6: 0xC0, 7: 0xFF, 8: 0x01}),  # bits 22..32
        (15, 2047, {24: 0xE0, 25: 0xFF}),  # bits 165..175, the last ones
        (3, 0b10000000001, {8: 0x02, 9: 0x08}),  # bits 33 and 43: data bytes 4 and 5
    ],
)
def test_single_channel_bit_positions(index, value, expected):
    data = encode_frame(MultiFrame(one_channel(index, value)))
    channel_bytes = {i: b for i, b in enumerate(data) if i >= 4 and b}
    assert channel_bytes == expected
    assert decode_frame(data).channels == one_channel(index, value)


@pytest.mark.parametrize(
    ('fields', 'byte1', 'byte2', 'byte3'),
    [
        ({}, 0x06, 0x30, 0x06),
        ({'bind': True}, 0x86, 0x30, 0x06),
        ({'autobind': True}, 0x46, 0x30, 0x06),
        ({'range_check': True}, 0x26, 0x30, 0x06),
        ({'bind': True, 'autobind': True, 'range_check': True}, 0xE6, 0x30, 0x06),
        ({'low_power': True, 'rx_num': 5, 'sub_protocol': 2}, 0x06, 0xA5, 0x06),
        ({'rx_num': 15, 'sub_protocol': 7}, 0x06, 0x7F, 0x06),
        ({'option': -1}, 0x06, 0x30, 0xFF),
        ({'option': dsm_option(6, max_throw=True)}, 0x06, 0x30, 0x86),
        ({'protocol': 31}, 0x1F, 0x30, 0x06),
    ],
)
def test_header_bytes(fields, byte1, byte2, byte3):
    frame = MultiFrame(CENTER, **fields)
    data = encode_frame(frame)
    assert data[:4] == bytes([HEADER, byte1, byte2, byte3])
    assert decode_frame(data) == frame


def test_random_round_trips():
    rng = random.Random(1)
    for _ in range(300):
        frame = MultiFrame(
            tuple(rng.randrange(2048) for _ in range(CHANNEL_COUNT)),
            protocol=rng.randrange(1, 32),
            sub_protocol=rng.randrange(8),
            rx_num=rng.randrange(16),
            option=rng.randrange(-128, 128),
            low_power=rng.random() < 0.5,
            bind=rng.random() < 0.5,
            range_check=rng.random() < 0.5,
            autobind=rng.random() < 0.5,
        )
        data = encode_frame(frame)
        assert len(data) == FRAME_LENGTH
        assert decode_frame(data) == frame


def test_dsm_option():
    assert dsm_option() == 6
    assert dsm_option(6, servo_11ms=True) == 0x46
    assert dsm_option(12, max_throw=True) == 0x8C - 256
    for bad in (2, 13):
        with pytest.raises(ValueError, match='3..12'):
            dsm_option(bad)


def test_parse_dsm_sub_protocol():
    assert parse_dsm_sub_protocol('DSMX_2F') == 3
    assert parse_dsm_sub_protocol('auto') == 4
    assert parse_dsm_sub_protocol('LEGACY_DSMX') == 1
    assert parse_dsm_sub_protocol(2) == 2
    with pytest.raises(ValueError, match='LEGACY_DSMX'):
        parse_dsm_sub_protocol('DSMX')  # ambiguous between firmware generations
    with pytest.raises(ValueError):
        parse_dsm_sub_protocol(8)
    with pytest.raises(TypeError):
        parse_dsm_sub_protocol(True)


@pytest.mark.parametrize(
    ('kwargs', 'reason'),
    [
        ({'channels': CENTER[:15]}, RejectReason.CHANNEL_COUNT),
        ({'channels': CENTER + (1024,)}, RejectReason.CHANNEL_COUNT),
        ({'channels': one_channel(4, 2048)}, RejectReason.CHANNEL_VALUE),
        ({'channels': one_channel(4, -1)}, RejectReason.CHANNEL_VALUE),
        ({'channels': (1024.0,) * 16}, RejectReason.CHANNEL_VALUE),
        ({'channels': CENTER, 'protocol': 0}, RejectReason.PROTOCOL),
        ({'channels': CENTER, 'protocol': 32}, RejectReason.PROTOCOL),
        ({'channels': CENTER, 'sub_protocol': 8}, RejectReason.FIELD),
        ({'channels': CENTER, 'rx_num': 16}, RejectReason.FIELD),
        ({'channels': CENTER, 'option': 128}, RejectReason.FIELD),
    ],
)
def test_encode_refuses_bad_fields(kwargs, reason):
    with pytest.raises(MultiFrameError) as info:
        MultiFrame(**kwargs)
    assert info.value.reason is reason


def test_encode_checks_calibrated_limits():
    limits = [(0, 2047)] * CHANNEL_COUNT
    limits[2] = (320, 1728)
    assert (
        encode_frame(MultiFrame(one_channel(2, 1728)), limits)[4:]
        == encode_frame(MultiFrame(one_channel(2, 1728)))[4:]
    )
    with pytest.raises(MultiFrameError) as info:
        encode_frame(MultiFrame(one_channel(2, 1729)), limits)
    assert info.value.reason is RejectReason.CHANNEL_LIMIT
    assert 'channel 2 = 1729' in str(info.value)


@pytest.mark.parametrize(
    ('data', 'reason'),
    [
        (encode_frame(MultiFrame(CENTER))[:25], RejectReason.LENGTH),
        (encode_frame(MultiFrame(CENTER)) + b'\x00', RejectReason.LENGTH),
        (b'\x54' + encode_frame(MultiFrame(CENTER))[1:], RejectReason.HEADER),  # protocols 32+
        (b'\x57' + encode_frame(MultiFrame(CENTER))[1:], RejectReason.HEADER),  # failsafe
        (bytes([0x55, 0x80]) + encode_frame(MultiFrame(CENTER))[2:], RejectReason.PROTOCOL),
    ],
)
def test_decode_refuses_malformed(data, reason):
    with pytest.raises(MultiFrameError) as info:
        decode_frame(data)
    assert info.value.reason is reason


def frames_without_stray_headers(count: int) -> list[bytes]:
    """Encoded frames whose bytes 1..25 hold no 0x55, so expected counts are exact."""
    out = []
    for i in range(count):
        data = encode_frame(MultiFrame(tuple(100 + 97 * i + 13 * c for c in range(16))))
        assert HEADER not in data[1:]
        out.append(data)
    return out


def test_stream_byte_by_byte():
    encoded = frames_without_stray_headers(3)
    decoder = MultiStreamDecoder()
    got = [f for byte in b''.join(encoded) for f in decoder.feed(bytes([byte]))]
    assert [encode_frame(f) for f in got] == encoded
    assert (decoder.frames, decoder.skipped_bytes, sum(decoder.rejected.values())) == (3, 0, 0)


def test_stream_frames_with_0x55_in_channels_stay_in_sync():
    frames = [MultiFrame(one_channel(0, 0x55)), MultiFrame((0x2AA,) * 16), MultiFrame(CENTER)]
    data = b''.join(encode_frame(f) for f in frames)
    assert data.count(HEADER) > len(frames)
    decoder = MultiStreamDecoder()
    assert decoder.feed(data[:30]) + decoder.feed(data[30:]) == frames
    assert decoder.skipped_bytes == 0


def test_stream_resyncs_after_garbage():
    f1, f2, f3 = frames_without_stray_headers(3)
    decoder = MultiStreamDecoder()
    # The 0x55 in the garbage is a false header: 26 bytes on, no header follows.
    got = decoder.feed(b'\x00\x55\x13\xff' + f1 + f2)
    assert [encode_frame(f) for f in got] == [f1, f2]
    assert decoder.rejected == {RejectReason.MISALIGNED: 1}
    assert decoder.skipped_bytes == 3
    # Garbage between frames after a run in sync: skipped, and the next frame resyncs.
    got = decoder.feed(b'\xaa\xbb' + f3)
    assert [encode_frame(f) for f in got] == [f3]
    assert decoder.skipped_bytes == 5


def test_stream_rejects_truncated_and_reserved_protocol_with_counts():
    f1, f2, f3, f4 = frames_without_stray_headers(4)
    reserved = f2[:1] + bytes([f2[1] & 0xE0]) + f2[2:]  # protocol number 0
    decoder = MultiStreamDecoder()
    got = decoder.feed(f1[:10] + f2 + reserved + f3)
    assert [encode_frame(f) for f in got] == [f2, f3]
    assert decoder.rejected == {RejectReason.MISALIGNED: 1, RejectReason.PROTOCOL: 1}
    assert decoder.skipped_bytes == 9 + 25  # rest of the truncated frame, rest of reserved
    assert decoder.feed(f4) == [decode_frame(f4)]
    assert decoder.frames == 3
