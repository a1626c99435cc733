"""NatNet as the SDK speaks it: 4.2 data descriptions, the connect packet's bitstream request,
unknown versions refused, the client following and trusting only its server, and the
Motive-like server answering what SDK clients send, checked against PyPI `natnet` (a decoder
and client written independently of this codec) over real UDP on 127.0.0.1.
"""

from __future__ import annotations

import logging
import socket
import struct
import threading
import time

import natnet as pypi_natnet
import pytest
from natnet.data_descriptions import DataDescriptions as PypiDescriptions
from natnet.packet_buffer import PacketBuffer as PypiBuffer
from natnet.version import Version as PypiVersion
from test_natnet_client import (
    FAST,
    LINKS,
    LOCALHOST,
    client_for,
    multicast_port_or_skip,
    poses,
    receive,
    running,
    server_config,
)

from swimmer_driver.natnet import (
    ClientConfig,
    ClientState,
    Connect,
    Frame,
    MessageId,
    ModelDefinitions,
    NatNetClient,
    NatNetError,
    RigidBodyDescription,
    RigidBodyMarker,
    ServerInfo,
    Version,
    decode_packet,
    encode_packet,
)
from swimmer_driver.natnet.server import UNRECOGNIZED_PAYLOAD
from swimmer_driver.natnet.version import layout_of

V41, V42, V43 = Version(4, 1), Version(4, 2), Version(4, 3)
HEADER = struct.Struct('<HH')
BODY = RigidBodyDescription(
    'link_2',
    12,
    parent_id=11,
    offset=(0.25, 0.0, -0.5),  # float32-exact values
    markers=(
        RigidBodyMarker((0.125, 0.25, 0.375), 7, 'm1'),
        RigidBodyMarker((-0.25, 0, 0), 8, 'm2'),
    ),
    orientation=(0.5, -0.5, 0.5, 0.5),
)


def test_42_rigid_body_descriptions_carry_an_orientation_after_the_offset() -> None:
    packet = encode_packet(ModelDefinitions((BODY,)), V42)
    assert decode_packet(packet, V42) == ModelDefinitions((BODY,))
    # PyPI natnet's independent decoder reads the same 4.2 bytes to the same values.
    theirs = PypiDescriptions.read_from_buffer(PypiBuffer(packet[4:]), PypiVersion(4, 2))
    (body,) = theirs.rigid_bodies
    assert (body.name, body.id_num, body.parent_id) == ('link_2', 12, 11)
    assert body.pos == pytest.approx(BODY.offset) and body.quat == pytest.approx(BODY.orientation)
    assert [m.name for m in body.markers] == ['m1', 'm2']
    # The 4.2 layout is the 4.1 one with 16 more bytes per rigid body description.
    assert len(packet) == len(encode_packet(ModelDefinitions((BODY,)), V41)) + 16
    with pytest.raises(NatNetError):
        decode_packet(packet, V41)


def test_a_version_the_codec_does_not_know_is_refused_by_name() -> None:
    layout_of(V42)
    for version in (V43, Version(5, 0), Version(2, 9)):
        with pytest.raises(NatNetError, match=f'unsupported NatNet version {version}'):
            layout_of(version)


def test_connect_requests_a_bitstream_and_3x_pings_decode() -> None:
    connects = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake_server:
        fake_server.bind((LOCALHOST, 0))
        client = NatNetClient(
            ClientConfig(LOCALHOST, fake_server.getsockname()[1], multicast=False, **FAST)
        )
        with client:
            client.poll(0.0)
            fake_server.settimeout(2.0)
            connects.append(decode_packet(fake_server.recv(2048), V41))
    (connect,) = connects
    assert isinstance(connect, Connect) and connect.bitstream_version == V42
    # NatNet 3.x's and PyPI natnet's connect: "Ping" and its NUL, no sender block.
    ping = decode_packet(HEADER.pack(MessageId.CONNECT, 5) + b'Ping\0', V41)
    assert isinstance(ping, Connect) and ping.name == 'Ping' and ping.bitstream_version is None


def request(port: int, packet: bytes, timeout: float = 2.0) -> bytes:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(timeout)
        sock.sendto(packet, (LOCALHOST, port))
        return sock.recv(65535)


def sdk_request(message_id: int, text: str = '') -> bytes:
    """A request as the SDK's Python sample client builds it: header with the declared size
    (0 for model-definition, frame and keep-alive requests), the text, and always a NUL."""
    size = len(text) + 1 if text else 0
    return HEADER.pack(message_id, size) + text.encode() + b'\0'


def test_server_answers_what_sdk_clients_send() -> None:
    with running(server_config(version=V42)) as server:
        port = server.command_port
        info = decode_packet(request(port, sdk_request(MessageId.CONNECT, 'Ping')), V42)
        assert isinstance(info, ServerInfo) and info.natnet_version == V42
        models = decode_packet(request(port, sdk_request(MessageId.REQUEST_MODEL_DEF)), V42)
        assert [b.name for b in models.rigid_bodies] == [b.name for b in LINKS]
        time.sleep(0.05)  # a frame streamed, so there is a last frame to answer with
        frame = decode_packet(request(port, sdk_request(MessageId.REQUEST_FRAME_OF_DATA)), V42)
        assert [b.id for b in frame.rigid_bodies] == [1, 2, 3]
        analog = request(port, sdk_request(MessageId.REQUEST, 'AnalogSamplesPerMocapFrame'))
        assert analog == HEADER.pack(MessageId.RESPONSE, 4) + struct.pack('<i', 0)
        bitstream = request(port, sdk_request(MessageId.REQUEST, 'Bitstream'))
        assert bitstream[4:] == b'Bitstream,4.2\0'
        unknown = request(port, sdk_request(MessageId.REQUEST, 'SetPlaybackTakeName,x'))
        assert unknown == HEADER.pack(MessageId.UNRECOGNIZED_REQUEST, 264) + bytes(264)
        assert len(UNRECOGNIZED_PAYLOAD) == 264 and server.stats.unrecognized == 1
        # A 4.x SDK connect: sender block "Ping" ..., requested version 4.2, and a NUL.
        block = bytearray(270)
        block[:4], block[265:269] = b'Ping', bytes((4, 2, 0, 0))
        sdk_connect = HEADER.pack(MessageId.CONNECT, 271) + bytes(block) + b'\0'
        assert isinstance(decode_packet(request(port, sdk_connect), V42), ServerInfo)
        assert server.stats.bad_packets == 0


def test_multicast_leaves_from_the_data_port_when_it_is_free() -> None:
    port = multicast_port_or_skip()
    with running(server_config(multicast=True, data_port=port)) as server:
        assert server.data_source_port == port
        client = client_for(server)
        with client:
            frames = receive(client, until=lambda frames: len(frames) >= 3)
        assert len(frames) >= 3
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as holder:
        holder.bind((LOCALHOST, port))  # taken without SO_REUSEADDR: another port is used
        with running(server_config(multicast=True, data_port=port)) as server:
            assert server.data_source_port != port


def test_pypi_natnet_connects_to_the_simulated_pool_and_receives_its_rigid_bodies() -> None:
    with running(server_config(version=V41)) as server:
        client = pypi_natnet.NatNetClient(
            server_ip_address=LOCALHOST,
            local_ip_address=LOCALHOST,
            command_port=server.command_port,
            use_multicast=False,
        )
        frames, descriptions = [], []
        client.on_data_frame_received_event.handlers.append(frames.append)
        client.on_data_description_received_event.handlers.append(descriptions.append)
        client.connect(timeout=5.0)
        try:
            assert client.server_info.nat_net_protocol_version == PypiVersion(4, 1)
            client.request_modeldef()
            end = time.monotonic() + 10.0
            while time.monotonic() < end and not (descriptions and len(frames) >= 20):
                client.update_sync()
                time.sleep(0.005)
        finally:
            client.shutdown()
    assert [b.name for b in descriptions[0].rigid_bodies] == ['link1', 'link2', 'link3']
    assert len(frames) >= 20
    for frame in frames:
        number = frame.prefix.frame_number
        timestamp = frame.suffix.timestamp
        expected = {b.id: b for b in poses(number, timestamp)}
        for body in frame.rigid_bodies:
            truth = expected[body.id_num]
            assert body.pos == pytest.approx(truth.position, abs=1e-6)
            assert body.rot == pytest.approx(truth.orientation)
            assert body.tracking_valid == truth.tracking_valid


def test_client_refuses_an_unknown_server_version_with_one_error_line(caplog) -> None:
    def fake_motive(sock: socket.socket, stop: threading.Event) -> None:
        info = ServerInfo('Motive', Version(3, 3), V43, 1_000_000_000, 1511, False, '0.0.0.0')
        packet = encode_packet(info, V42)  # server info decodes the same in every version
        sock.settimeout(0.05)
        while not stop.is_set():
            try:
                data, address = sock.recvfrom(2048)
            except TimeoutError:
                continue
            sock.sendto(packet, address)

    stop = threading.Event()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((LOCALHOST, 0))
        thread = threading.Thread(target=fake_motive, args=(sock, stop), daemon=True)
        thread.start()
        client = NatNetClient(
            ClientConfig(LOCALHOST, sock.getsockname()[1], multicast=False, refused_retry=0.2)
        )
        with caplog.at_level(logging.ERROR, logger='swimmer_driver.natnet.client'), client:
            receive(client, 1.0)
            assert client.state is ClientState.REFUSED and client.stats.refused >= 3
        stop.set()
        thread.join()
    lines = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(lines) == 1 and 'streams NatNet 4.3' in lines[0] and '4.0 to 4.2' in lines[0]
    assert 'not streaming' in client.stats.last_error


def test_a_unicast_client_follows_a_multicast_server() -> None:
    port = multicast_port_or_skip()
    with running(server_config(multicast=True, data_port=port)) as server:
        client = client_for(server, multicast=False)  # configured unicast, Motive multicasts
        with client:
            frames = receive(client, until=lambda frames: len(frames) >= 10)
        assert len(frames) >= 10 and client.multicast
        assert client.stats.reconnects == 0


def test_a_multicast_client_follows_a_unicast_server() -> None:
    with running(server_config(multicast=False)) as server:
        client = client_for(server, multicast=True, data_port=0)
        with client:
            frames = receive(client, until=lambda frames: len(frames) >= 10)
        assert len(frames) >= 10 and not client.multicast


def test_server_info_and_models_only_from_the_server_and_well_formed() -> None:
    with running(server_config()) as server:
        client = client_for(server)
        with client:
            client.connect(timeout=5.0)
            adopted = client.stats.handshakes
            # A corrupted server info from the server itself, while streaming: not adopted.
            bogus = ServerInfo('Motive', Version(3, 1), V41, 0, 0, True, '10.0.0.1')
            client._handle(encode_packet(bogus, V41))
            # Model definitions from another sender on the data path: not adopted.
            stray = encode_packet(ModelDefinitions((RigidBodyDescription('wand', 99),)), V41)
            client._handle(stray, from_server=False)
            frames = receive(client, 0.5)
            assert client.stats.handshakes == adopted and client.stats.reconnects == 0
            assert [b.name for b in client.model_definitions.rigid_bodies] == [
                b.name for b in LINKS
            ]
            assert len(frames) > 10
            # During a handshake, a malformed answer is refused and the real one taken.
            client._begin_handshake('test')
            client._handle(encode_packet(bogus, V41))
            assert client.state is ClientState.CONNECTING and client.stats.refused == 1
            client.connect(timeout=5.0)
            assert client.server_info.clock_frequency_hz > 0


def test_a_single_frame_number_from_nowhere_does_not_restart_the_handshake() -> None:
    with running(server_config()) as server:
        client = client_for(server)
        with client:
            client.connect(timeout=5.0)
            receive(client, until=lambda frames: len(frames) >= 5)
            client._on_frame(Frame(10**9), time.monotonic())  # far ahead, then back: one
            frames = receive(client, 0.5)
        assert len(frames) > 10 and client.stats.reconnects == 0
