"""NatNet codec: encode/decode identity for every supported version, version-dependent
layouts, and rejection of truncated, bit-flipped and random packets with NatNetError only."""

from __future__ import annotations

import random
import struct

import pytest

from swimmer_driver.natnet import (
    SUPPORTED_VERSIONS,
    AnalogData,
    Asset,
    AssetDescription,
    CameraDescription,
    Connect,
    DeviceDescription,
    Disconnect,
    Discovery,
    EchoRequest,
    EchoResponse,
    ForcePlateDescription,
    Frame,
    KeepAlive,
    LabeledMarker,
    MarkerDescription,
    MarkerSet,
    MarkerSetDescription,
    MessageString,
    ModelDefinitions,
    NatNetError,
    Request,
    RequestFrameOfData,
    RequestModelDef,
    Response,
    RigidBody,
    RigidBodyDescription,
    RigidBodyMarker,
    ServerInfo,
    Skeleton,
    SkeletonDescription,
    Timecode,
    UnknownDescription,
    UnrecognizedRequest,
    Version,
    decode_packet,
    encode_packet,
)
from swimmer_driver.natnet.packet import HEADER

V30, V31, V40, V41, V42 = SUPPORTED_VERSIONS
INT32_MAX = 2**31 - 1
UINT32_MAX = 2**32 - 1
UINT64_MAX = 2**64 - 1


def f32(rng: random.Random, scale: float = 10.0) -> float:
    """A float that survives float32 unchanged."""
    return struct.unpack('<f', struct.pack('<f', rng.uniform(-scale, scale)))[0]


def vec3(rng: random.Random) -> tuple[float, float, float]:
    return (f32(rng), f32(rng), f32(rng))


def quat(rng: random.Random) -> tuple[float, float, float, float]:
    return (f32(rng, 1), f32(rng, 1), f32(rng, 1), f32(rng, 1))


def name(rng: random.Random) -> str:
    return ''.join(rng.choice('abcXYZ_019 ü') for _ in range(rng.randrange(0, 12)))


def some(rng: random.Random, make, most: int = 4) -> tuple:
    return tuple(make() for _ in range(rng.randrange(0, most + 1)))


def random_rigid_body(rng: random.Random) -> RigidBody:
    return RigidBody(
        rng.randrange(-5, 1000), vec3(rng), quat(rng), f32(rng, 0.01), rng.random() < 0.8
    )


def random_marker(rng: random.Random) -> LabeledMarker:
    return LabeledMarker(
        rng.randrange(0, UINT32_MAX) - 2**31,
        vec3(rng),
        f32(rng, 0.05),
        rng.randrange(-(2**15), 2**15),
        f32(rng, 0.01),
    )


def random_frame(rng: random.Random, version: Version) -> Frame:
    """A frame with every section populated that `version` carries."""
    v41 = version >= (4, 1)
    return Frame(
        frame_number=rng.randrange(-(2**31), INT32_MAX),
        rigid_bodies=some(rng, lambda: random_rigid_body(rng), 6),
        marker_sets=some(rng, lambda: MarkerSet(name(rng), some(rng, lambda: vec3(rng)))),
        unlabeled_markers=some(rng, lambda: vec3(rng)),
        skeletons=some(
            rng, lambda: Skeleton(rng.randrange(100), some(rng, lambda: random_rigid_body(rng))), 2
        ),
        assets=some(
            rng,
            lambda: Asset(
                rng.randrange(100),
                some(rng, lambda: random_rigid_body(rng)),
                some(rng, lambda: random_marker(rng)),
            ),
            2,
        )
        if v41
        else (),
        labeled_markers=some(rng, lambda: random_marker(rng), 8),
        force_plates=some(
            rng,
            lambda: AnalogData(
                rng.randrange(10), some(rng, lambda: some(rng, lambda: f32(rng, 100), 5), 3)
            ),
            2,
        ),
        devices=some(
            rng,
            lambda: AnalogData(
                rng.randrange(10), some(rng, lambda: some(rng, lambda: f32(rng, 5), 5), 3)
            ),
            2,
        ),
        timecode=Timecode(rng.randrange(UINT32_MAX), rng.randrange(UINT32_MAX)),
        timestamp=rng.uniform(0, 1e6),
        camera_mid_exposure=rng.randrange(UINT64_MAX),
        camera_data_received=rng.randrange(UINT64_MAX),
        transmit=rng.randrange(UINT64_MAX),
        precision_seconds=rng.randrange(UINT32_MAX) if v41 else 0,
        precision_fraction=rng.randrange(UINT32_MAX) if v41 else 0,
        params=rng.randrange(-(2**15), 2**15),
    )


def random_rigid_body_description(rng: random.Random, version: Version) -> RigidBodyDescription:
    named = version >= (4, 0)
    markers = some(
        rng, lambda: RigidBodyMarker(vec3(rng), rng.randrange(-9, 99), name(rng) if named else '')
    )
    return RigidBodyDescription(
        name(rng), rng.randrange(-1, 500), rng.randrange(-1, 500), vec3(rng), markers
    )


def random_model_definitions(rng: random.Random, version: Version) -> ModelDefinitions:
    """Model definitions with every description type `version` can carry."""
    makers = [
        lambda: MarkerSetDescription(name(rng), some(rng, lambda: name(rng))),
        lambda: random_rigid_body_description(rng, version),
        lambda: SkeletonDescription(
            name(rng),
            rng.randrange(50),
            some(rng, lambda: random_rigid_body_description(rng, version), 3),
        ),
        lambda: ForcePlateDescription(
            rng.randrange(9),
            name(rng),
            f32(rng),
            f32(rng),
            vec3(rng),
            tuple(tuple(f32(rng) for _ in range(12)) for _ in range(12)),
            tuple(vec3(rng) for _ in range(4)),
            rng.randrange(9),
            rng.randrange(9),
            some(rng, lambda: name(rng)),
        ),
        lambda: DeviceDescription(
            rng.randrange(9),
            name(rng),
            name(rng),
            rng.randrange(9),
            rng.randrange(9),
            some(rng, lambda: name(rng)),
        ),
        lambda: CameraDescription(name(rng), vec3(rng), quat(rng)),
        lambda: AssetDescription(
            name(rng),
            rng.randrange(5),
            rng.randrange(99),
            some(rng, lambda: random_rigid_body_description(rng, version), 2),
            some(
                rng,
                lambda: MarkerDescription(
                    name(rng), rng.randrange(99), vec3(rng), f32(rng, 0.1), rng.randrange(2**15)
                ),
            ),
        ),
    ]
    if version >= (4, 1):
        makers.append(
            lambda: UnknownDescription(rng.randrange(7, 99), rng.randbytes(rng.randrange(0, 20)))
        )
    return ModelDefinitions(tuple(rng.choice(makers)() for _ in range(rng.randrange(0, 9))))


def random_command(rng: random.Random) -> object:
    version = Version(*(rng.randrange(256) for _ in range(4)))
    choices = [
        lambda: Connect(name(rng), version, version),
        lambda: Connect(name(rng), version, version, rng.random() < 0.5, version),
        lambda: Discovery(name(rng), version, version),
        lambda: ServerInfo(
            name(rng),
            version,
            version,
            rng.randrange(UINT64_MAX),
            rng.randrange(2**16),
            rng.random() < 0.5,
            '.'.join(str(rng.randrange(256)) for _ in range(4)),
        ),
        lambda: EchoRequest(rng.randrange(UINT64_MAX)),
        lambda: EchoResponse(rng.randrange(UINT64_MAX), rng.randrange(UINT64_MAX)),
        lambda: Request(name(rng)),
        lambda: Response(rng.randbytes(rng.randrange(9))),
        lambda: UnrecognizedRequest(rng.randbytes(rng.randrange(9))),
        lambda: MessageString(name(rng)),
        RequestModelDef,
        RequestFrameOfData,
        KeepAlive,
        Disconnect,
    ]
    return rng.choice(choices)()


def valid_packets(seed: int, count: int) -> list[tuple[Version, bytes]]:
    """Packets of every kind in every version."""
    rng = random.Random(seed)
    packets = []
    for i in range(count):
        version = SUPPORTED_VERSIONS[i % len(SUPPORTED_VERSIONS)]
        kind = i % 3
        message = (
            random_frame(rng, version)
            if kind == 0
            else random_model_definitions(rng, version)
            if kind == 1
            else random_command(rng)
        )
        packets.append((version, encode_packet(message, version)))
    return packets


@pytest.mark.parametrize('version', SUPPORTED_VERSIONS, ids=str)
def test_frames_survive_encode_decode(version: Version) -> None:
    rng = random.Random(7)
    for _ in range(300):
        frame = random_frame(rng, version)
        packet = encode_packet(frame, version)
        assert decode_packet(packet, version) == frame
        assert Frame.deserialize(packet[HEADER.size :], version) == frame


@pytest.mark.parametrize('version', SUPPORTED_VERSIONS, ids=str)
def test_model_definitions_survive_encode_decode(version: Version) -> None:
    rng = random.Random(11)
    for _ in range(200):
        definitions = random_model_definitions(rng, version)
        assert decode_packet(encode_packet(definitions, version), version) == definitions


def test_command_messages_survive_encode_decode() -> None:
    rng = random.Random(13)
    for _ in range(500):
        message = random_command(rng)
        assert decode_packet(encode_packet(message, V31), V31) == message


def test_rigid_body_lookup_by_id_and_name() -> None:
    definitions = ModelDefinitions(
        (
            MarkerSetDescription('all', ('a', 'b')),
            RigidBodyDescription('link1', 3),
            SkeletonDescription('fish', 1, (RigidBodyDescription('bone', 9),)),
            RigidBodyDescription('link2', 4, parent_id=3, offset=(0.1, 0.0, 0.0)),
        )
    )
    assert definitions.rigid_body_names() == {3: 'link1', 4: 'link2'}
    assert definitions.rigid_body_ids() == {'link1': 3, 'link2': 4}
    assert [s.name for s in definitions.marker_sets] == ['all']


def test_4_1_adds_section_sizes_assets_and_precision_timestamp() -> None:
    frame = Frame(5, rigid_bodies=(RigidBody(1, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0)),))
    lengths = {version: len(encode_packet(frame, version)) for version in SUPPORTED_VERSIONS}
    assert lengths[V30] == lengths[V31] == lengths[V40]
    sections_3x = 7  # marker sets .. devices, each with an int32 count
    byte_counts_4_1 = (sections_3x + 1) * 4  # one per section, the asset section included
    asset_count, precision_timestamp = 4, 8
    assert lengths[V41] - lengths[V30] == byte_counts_4_1 + asset_count + precision_timestamp


def test_4_1_section_byte_counts_are_checked() -> None:
    frame = Frame(5, rigid_bodies=(RigidBody(1, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0)),))
    packet = bytearray(encode_packet(frame, V41))
    # header, frame number, then marker sets and unlabeled markers (count and size, both 0)
    rigid_body_size_at = HEADER.size + 4 + 8 + 8 + 4
    assert struct.unpack_from('<i', packet, rigid_body_size_at)[0] == 38
    for wrong in (37, 39, -1, 10_000):
        struct.pack_into('<i', packet, rigid_body_size_at, wrong)
        with pytest.raises(NatNetError, match='rigid body'):
            decode_packet(bytes(packet), V41)


def test_assets_and_precision_timestamp_dropped_before_4_1() -> None:
    frame = random_frame(random.Random(3), V41)
    frame = Frame(
        frame.frame_number,
        assets=(Asset(1, (), ()),),
        precision_seconds=9,
        rigid_bodies=frame.rigid_bodies,
        timestamp=frame.timestamp,
    )
    decoded = decode_packet(encode_packet(frame, V31), V31)
    assert decoded.assets == () and decoded.precision_seconds == 0
    assert decoded.rigid_bodies == frame.rigid_bodies


def test_rigid_body_marker_names_from_4_0() -> None:
    body = RigidBodyDescription('b', 1, markers=(RigidBodyMarker((1.0, 0.0, 0.0), 7, 'm1'),))
    definitions = ModelDefinitions((body,))
    with_names = len(encode_packet(definitions, V40))
    assert with_names - len(encode_packet(definitions, V31)) == len('m1\0')
    assert decode_packet(encode_packet(definitions, V31), V31).rigid_bodies[0].markers[0].name == ''


def test_unknown_description_type_skipped_in_4_1_rejected_before() -> None:
    unknown = UnknownDescription(42, b'\x01\x02\x03')
    definitions = ModelDefinitions((unknown, RigidBodyDescription('after', 8)))
    assert decode_packet(encode_packet(definitions, V41), V41) == definitions
    packet = bytearray(encode_packet(ModelDefinitions((RigidBodyDescription('x', 1),)), V31))
    struct.pack_into('<i', packet, HEADER.size + 4, 42)
    with pytest.raises(NatNetError, match='unknown data description type 42 at offset 8'):
        decode_packet(bytes(packet), V31)


def test_tracking_valid_is_bit_0_of_rigid_body_params() -> None:
    params_at = HEADER.size + 4 + 4 + 4 + 4 + 4 + 28 + 4  # frame, 2 counts, count, id, pose, error
    for valid, params in ((True, 1), (False, 0)):
        frame = Frame(1, rigid_bodies=(RigidBody(2, (0.0,) * 3, (0.0,) * 4, 0.0, valid),))
        packet = bytearray(encode_packet(frame, V30))
        assert struct.unpack_from('<h', packet, params_at)[0] == params
    for params, valid in ((0x03, True), (0x02, False), (-1, True)):
        struct.pack_into('<h', packet, params_at, params)
        assert decode_packet(bytes(packet), V30).rigid_bodies[0].tracking_valid is valid


def test_labeled_marker_id_and_flags() -> None:
    marker = LabeledMarker((2 << 16) | 50007, (0.0, 0.0, 0.0), params=0x1A)
    assert (marker.model_id, marker.marker_id) == (2, 50007)
    assert (marker.occluded, marker.point_cloud_solved, marker.model_solved) == (False, True, False)
    assert (marker.has_model, marker.unlabeled, marker.active) == (True, True, False)


def test_timecode_and_latencies() -> None:
    assert str(Timecode(0x01020304, 5)) == '01:02:03:04.5'
    assert str(Timecode()) == '00:00:00:00.0'
    frame = Frame(
        1, camera_mid_exposure=1_000, camera_data_received=5_000, transmit=6_000, params=0x02
    )
    assert frame.system_latency(1_000_000) == pytest.approx(0.005)
    assert frame.software_latency(1_000_000) == pytest.approx(0.001)
    assert frame.tracked_models_changed and not frame.is_recording


@pytest.mark.parametrize(
    'message, match',
    [
        (Frame(2**31), 'Frame'),
        (Frame(1, rigid_bodies=(RigidBody(1, (0.0, 0.0), (0.0,) * 4),)), 'Frame'),
        (ServerInfo('x' * 256, Version(1), Version(3), 1, 1, True, '239.255.42.99'), 'ServerInfo'),
        (ServerInfo('m', Version(1), Version(3), 1, 1, True, 'not-an-address'), 'ServerInfo'),
        (Request('with\0nul'), 'Request'),
        (Response(b'\0' * 70_000), 'exceeds'),
        (ModelDefinitions((UnknownDescription(9, b''),)), 'needs NatNet 4.1'),
    ],
)
def test_unencodable_messages_raise_natnet_error(message: object, match: str) -> None:
    with pytest.raises(NatNetError, match=match):
        encode_packet(message, V31)


def test_version_text() -> None:
    assert Version.parse('4.1') == (4, 1, 0, 0) and str(Version.parse('3.0.1.2')) == '3.0.1.2'
    assert Version(4, 0) < Version(4, 1) < Version(4, 1, 0, 1)
    for text in ('', '4.x', '1.2.3.4.5'):
        with pytest.raises(ValueError):
            Version.parse(text)


def test_versions_outside_3_and_4_rejected() -> None:
    packet = encode_packet(Frame(1), V31)
    for version in (Version(2, 9), Version(5, 0)):
        with pytest.raises(NatNetError, match='unsupported NatNet version'):
            decode_packet(packet, version)


def test_header_must_match_datagram() -> None:
    packet = encode_packet(EchoRequest(7), V31)
    with pytest.raises(NatNetError, match='declares 8 payload bytes, the datagram carries 9'):
        decode_packet(packet + b'\0', V31)
    with pytest.raises(NatNetError, match='unknown message id 77'):
        decode_packet(HEADER.pack(77, 0), V31)
    with pytest.raises(NatNetError, match='truncated packet header'):
        decode_packet(b'\x07', V31)


def test_every_truncation_is_rejected() -> None:
    """Cut at every length, with the header's size patched to match: frames, model
    definitions and server info all need their last byte."""
    rng = random.Random(17)
    attempts = rejected = 0
    for i in range(80):
        version = SUPPORTED_VERSIONS[i % len(SUPPORTED_VERSIONS)]
        message = [
            random_frame(rng, version),
            random_model_definitions(rng, version),
            ServerInfo('Motive', version, version, 10**7, 1511, True, '239.255.42.99'),
        ][i % 3]
        packet = encode_packet(message, version)
        for length in range(HEADER.size, len(packet)):
            cut = (
                HEADER.pack(message.MESSAGE_ID, length - HEADER.size) + packet[HEADER.size : length]
            )
            attempts += 1
            with pytest.raises(NatNetError):
                decode_packet(cut, version)
            rejected += 1
    assert rejected == attempts > 10_000


def test_bit_flips_raise_natnet_error_or_decode() -> None:
    rng = random.Random(19)
    packets = valid_packets(23, 240)
    outcomes = {'decoded': 0, 'rejected': 0}
    for _ in range(6000):
        version, packet = rng.choice(packets)
        flipped = bytearray(packet)
        for _ in range(rng.randrange(1, 4)):
            flipped[rng.randrange(len(flipped))] ^= 1 << rng.randrange(8)
        try:
            decode_packet(bytes(flipped), version)
        except NatNetError:
            outcomes['rejected'] += 1
        else:
            outcomes['decoded'] += 1
    assert outcomes['rejected'] > 1000 and outcomes['decoded'] > 1000


def test_random_and_misversioned_packets_raise_natnet_error_only() -> None:
    rng = random.Random(29)
    rejected = 0
    for _ in range(4000):
        message_id = rng.choice([0, 1, 2, 3, 4, 5, 7, 12, 13, 14, 100, rng.randrange(2**16)])
        payload = rng.randbytes(rng.randrange(0, 400))
        size = len(payload) if rng.random() < 0.9 else rng.randrange(2**16)
        try:
            decode_packet(HEADER.pack(message_id, size) + payload, rng.choice(SUPPORTED_VERSIONS))
        except NatNetError:
            rejected += 1
    for _, packet in valid_packets(31, 120):
        for other in SUPPORTED_VERSIONS:
            try:
                decode_packet(packet, other)
            except NatNetError:
                rejected += 1
    assert rejected > 2900  # most: connects shorter than a sender block decode as 3.x pings
