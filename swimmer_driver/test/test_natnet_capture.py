"""Real Motive traffic (Motive 2.1, NatNet 3.0): every datagram of the recorded session
decodes to what OptiTrack's SDK sample client printed for it.

The sample client prints numbers with two decimals (%3.2f), so decoded values are compared
as the same formatted strings. Its transcript covers frames 162734-162984; the capture goes
on to frame 163251, and those frames are checked for decoding and byte-exact re-encoding.
"""

from __future__ import annotations

import struct
from collections import Counter
from decimal import ROUND_HALF_UP, Decimal
from itertools import pairwise
from pathlib import Path

import pytest
from natnet_capture import (
    UdpDatagram,
    read_pcapng,
    read_sample_client_descriptions,
    read_sample_client_frames,
    read_sample_client_server,
)

from swimmer_driver.mocap.frame_check import FrameCheck
from swimmer_driver.natnet import (
    Connect,
    Discovery,
    EchoRequest,
    EchoResponse,
    Frame,
    MessageId,
    ModelDefinitions,
    Request,
    RequestModelDef,
    Response,
    RigidBodyDescription,
    ServerInfo,
    UnrecognizedRequest,
    Version,
    decode_packet,
    encode_packet,
    peek_message_id,
)

DATA = Path(__file__).resolve().parents[2].parent / 'shared' / 'data' / 'natnet'
pytestmark = pytest.mark.skipif(
    not DATA.is_dir(),
    reason=f'the recorded Motive session is not here ({DATA}): '
    "it lives in the lab's shared data next to the project, not in the repository",
)
CAPTURE = DATA / 'raw' / 'traffic.pcapng'
TRANSCRIPT = DATA / 'raw' / 'SampleClient_output.txt'
COMMAND_PORT = 1510
DATA_PORT = 1511
CENT = Decimal('0.01')


def printed(value: float) -> str:
    """`value` as the sample client's %3.2f printed it. The Windows C runtime it ran on
    rounds the 17-significant-digit decimal form, ties away from zero: 1356.175 (binary
    1356.17499999999995...) prints as 1356.18, where Python's exact rounding gives 1356.17."""
    return str(Decimal(f'{value:.17g}').quantize(CENT, ROUND_HALF_UP))


def two_decimals(*values: float) -> tuple[str, ...]:
    return tuple(map(printed, values))


@pytest.fixture(scope='module')
def datagrams() -> list[UdpDatagram]:
    return list(read_pcapng(CAPTURE))


@pytest.fixture(scope='module')
def server_info(datagrams: list[UdpDatagram]) -> ServerInfo:
    infos = {
        decode_packet(d.payload, Version(3))
        for d in datagrams
        if peek_message_id(d.payload) == MessageId.SERVER_INFO
    }
    assert len(infos) == 1
    return infos.pop()


@pytest.fixture(scope='module')
def frames(datagrams: list[UdpDatagram], server_info: ServerInfo) -> list[Frame]:
    """Every frame, decoded with the version the server announced."""
    return [
        decode_packet(d.payload, server_info.natnet_version)
        for d in datagrams
        if peek_message_id(d.payload) == MessageId.FRAME_OF_DATA
    ]


def test_capture_holds_the_whole_session(datagrams: list[UdpDatagram]) -> None:
    kinds = Counter(MessageId(peek_message_id(d.payload)) for d in datagrams)
    assert kinds == {
        MessageId.FRAME_OF_DATA: 518,
        MessageId.ECHO_REQUEST: 9,
        MessageId.ECHO_RESPONSE: 9,
        MessageId.REQUEST: 4,
        MessageId.RESPONSE: 3,
        MessageId.SERVER_INFO: 2,
        MessageId.DISCOVERY: 1,
        MessageId.CONNECT: 1,
        MessageId.REQUEST_MODEL_DEF: 1,
        MessageId.MODEL_DEF: 1,
        MessageId.UNRECOGNIZED_REQUEST: 1,
    }


def test_server_info_matches_sample_client(
    server_info: ServerInfo, datagrams: list[UdpDatagram]
) -> None:
    transcript = read_sample_client_server(TRANSCRIPT)
    assert server_info.app_name == transcript['app_name'] == 'Motive'
    assert str(server_info.app_version) == transcript['app_version']
    assert str(server_info.natnet_version) == transcript['natnet_version'] == '3.0.0.0'
    frame_destinations = {
        d.destination for d in datagrams if peek_message_id(d.payload) == MessageId.FRAME_OF_DATA
    }
    assert frame_destinations == {(server_info.multicast_group, server_info.data_port)}
    assert server_info.multicast and server_info.data_port == DATA_PORT
    frame_sources = {
        d.source[0] for d in datagrams if peek_message_id(d.payload) == MessageId.FRAME_OF_DATA
    }
    assert frame_sources == {transcript['server_ip']}


def test_every_frame_matches_sample_client(frames: list[Frame], server_info: ServerInfo) -> None:
    by_number = {frame.frame_number: frame for frame in frames}
    printed_frames = read_sample_client_frames(TRANSCRIPT)
    assert len(printed_frames) == 251
    hz = server_info.clock_frequency_hz
    for transcript in printed_frames:
        frame = by_number[transcript.frame_number]
        assert printed(frame.timestamp) == transcript.timestamp
        assert printed(frame.software_latency(hz) * 1e3) == transcript.software_latency_ms
        assert printed(frame.system_latency(hz) * 1e3) == transcript.system_latency_ms
        assert str(frame.timecode) == transcript.timecode
        assert [two_decimals(*m) for m in frame.unlabeled_markers] == transcript.other_markers
        assert len(frame.rigid_bodies) == len(transcript.rigid_bodies)
        for body, printed_body in zip(frame.rigid_bodies, transcript.rigid_bodies, strict=True):
            assert body.id == printed_body.id
            assert printed(body.mean_error) == printed_body.error
            assert int(body.tracking_valid) == printed_body.valid
            assert two_decimals(*body.position, *body.orientation) == printed_body.pose
        assert len(frame.skeletons) == transcript.skeleton_count
        assert [
            (
                m.model_id,
                m.marker_id,
                int(m.occluded),
                int(m.point_cloud_solved),
                int(m.model_solved),
                printed(m.size),
                two_decimals(*m.position),
            )
            for m in frame.labeled_markers
        ] == [
            (
                p.model_id,
                p.marker_id,
                p.occluded,
                p.point_cloud_solved,
                p.model_solved,
                p.size,
                p.position,
            )
            for p in transcript.labeled_markers
        ]
        assert len(frame.force_plates) == transcript.force_plate_count
        assert len(frame.devices) == transcript.device_count


def test_every_captured_frame_decodes_and_reencodes_exactly(
    datagrams: list[UdpDatagram], frames: list[Frame], server_info: ServerInfo
) -> None:
    numbers = [frame.frame_number for frame in frames]
    assert numbers == list(range(162734, 163252))
    payloads = [d.payload for d in datagrams if peek_message_id(d.payload) == 7]
    for frame, payload in zip(frames, payloads, strict=True):
        assert encode_packet(frame, server_info.natnet_version) == payload
    # 120 Hz: Motive's software clock advances one period per frame
    steps = [b.timestamp - a.timestamp for a, b in pairwise(frames)]
    assert min(steps) == pytest.approx(1 / 120, abs=1e-9)
    assert max(steps) == pytest.approx(1 / 120, abs=1e-9)


def test_model_definitions_match_sample_client(datagrams: list[UdpDatagram]) -> None:
    (payload,) = [d.payload for d in datagrams if peek_message_id(d.payload) == MessageId.MODEL_DEF]
    definitions = decode_packet(payload, Version(3))
    assert isinstance(definitions, ModelDefinitions)
    assert encode_packet(definitions, Version(3)) == payload
    transcript = read_sample_client_descriptions(TRANSCRIPT)
    assert [d.DATA_TYPE for d in definitions.descriptions] == [p.data_type for p in transcript]
    for description, expected in zip(definitions.descriptions, transcript, strict=True):
        assert description.name == expected.name
        if isinstance(description, RigidBodyDescription):
            assert (description.id, description.parent_id) == (expected.id, expected.parent_id)
            assert two_decimals(*description.offset) == expected.offset
            assert [
                two_decimals(*m.offset) for m in description.markers
            ] == expected.marker_positions
        else:
            assert list(description.marker_names) == expected.marker_names
    assert definitions.rigid_body_names() == {2: 'RaceQuad'}


def test_command_traffic_decodes(datagrams: list[UdpDatagram]) -> None:
    messages = [
        (d, decode_packet(d.payload, Version(3)))
        for d in datagrams
        if COMMAND_PORT in (d.source[1], d.destination[1])
    ]
    hello = [m for _, m in messages if isinstance(m, Connect)]
    assert [type(m) for m in hello] == [Discovery, Connect]
    assert all(m.name == 'NatNetLib' and m.natnet_version == Version(3) for m in hello)
    connect_datagram = next(d for d, m in messages if type(m) is Connect)
    assert encode_packet(hello[1], Version(3)) == connect_datagram.payload
    requests = [m.command for _, m in messages if isinstance(m, Request)]
    assert requests[1:] == ['FrameRate', 'AnalogSamplesPerMocapFrame', 'TestRequest']
    assert any(isinstance(m, RequestModelDef) for _, m in messages)
    assert sum(isinstance(m, UnrecognizedRequest) for _, m in messages) == 1  # "TestRequest"
    # The answer to FrameRate is a float32: the transcript's "Mocap Framerate : 120.00".
    responses = [m for _, m in messages if type(m) is Response]
    frame_rate = struct.unpack('<f', responses[1].payload)[0]
    assert printed(frame_rate) == read_sample_client_server(TRANSCRIPT)['frame_rate']
    echoes = [m.timestamp for _, m in messages if isinstance(m, EchoRequest)]
    answered = [m.request_timestamp for _, m in messages if isinstance(m, EchoResponse)]
    assert echoes == answered and len(echoes) == 9


def test_fixture_packets_are_the_captured_ones(
    datagrams: list[UdpDatagram], frames: list[Frame]
) -> None:
    payloads = {d.payload for d in datagrams}
    for name in (
        'mocapframe_packet_v3.bin',
        'modeldef_packet_v3.bin',
        'serverinfo_packet_v3.bin',
        'echorequest_packet_v3.bin',
        'echoresponse_packet_v3.bin',
        'requestmodeldef_packet_v3.bin',
        'connect_packet_v3.bin',
        'discovery_packet_v3.bin',
    ):
        assert (DATA / name).read_bytes() in payloads, name
    assert decode_packet((DATA / 'mocapframe_packet_v3.bin').read_bytes(), Version(3)) == frames[0]


def test_occluded_marker_frame() -> None:
    frame = decode_packet((DATA / 'mocapframe_packet_occluded_v3.bin').read_bytes(), Version(3))
    assert [(s.name, len(s.markers)) for s in frame.marker_sets] == [('FakeTree', 5), ('all', 5)]
    assert [(m.model_id, m.marker_id, m.occluded) for m in frame.labeled_markers] == [
        (7, 2, True),
        (7, 3, False),
        (7, 4, False),
        (7, 5, False),
    ]
    (body,) = frame.rigid_bodies
    assert body.id == 7 and body.tracking_valid
    # The occluded marker is still listed in the marker set, at its model-filled position.
    assert frame.labeled_markers[0].position in frame.marker_sets[0].markers


def test_every_captured_frame_passes_the_bridges_frame_check(frames: list[Frame]) -> None:
    """Motive's frame numbers and times advance together exactly: nothing real is dropped."""
    check = FrameCheck()
    assert [check.check(frame) for frame in frames] == [''] * len(frames)
    assert check.restarts == 0 and len(frames) > 500
