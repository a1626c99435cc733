"""NatNet client and simulated server over real UDP on 127.0.0.1: handshake, model
definitions, frames at rate, drops, keep-alive, restarts and version changes."""

from __future__ import annotations

import contextlib
import socket
import struct
import time
from collections.abc import Callable, Iterator

import pytest

from swimmer_driver.natnet import (
    DEFAULT_MULTICAST_GROUP,
    ClientConfig,
    ClientState,
    EchoRequest,
    EchoResponse,
    Frame,
    ModelDefinitions,
    NatNetClient,
    NatNetServer,
    Request,
    Response,
    RigidBody,
    RigidBodyDescription,
    ServerConfig,
    UnrecognizedRequest,
    Version,
    decode_packet,
    encode_packet,
)
from swimmer_driver.natnet.server import TICKS_PER_SECOND

LOCALHOST = '127.0.0.1'
V31, V41 = Version(3, 1), Version(4, 1)
LINKS = [
    RigidBodyDescription('link1', 1),
    RigidBodyDescription('link2', 2),
    RigidBodyDescription('link3', 3),
]
FAST = {'retry_interval': 0.05, 'frame_timeout': 0.3, 'keepalive_interval': 0.1}


def poses(frame_number: int, timestamp: float) -> list[RigidBody]:
    """Link k at x = k, y = timestamp; link 3 lost on odd frames."""
    return [
        RigidBody(
            k,
            (float(k), timestamp, 0.0),
            (0.0, 0.0, 0.0, 1.0),
            tracking_valid=not (k == 3 and frame_number % 2),
        )
        for k in (1, 2, 3)
    ]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((LOCALHOST, 0))
        return probe.getsockname()[1]


def multicast_port_or_skip() -> int:
    """A port multicast can loop back on through 127.0.0.1, or skip the test."""
    port = free_udp_port()
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
    ):
        try:
            rx.bind(('', port))
            rx.setsockopt(
                socket.IPPROTO_IP,
                socket.IP_ADD_MEMBERSHIP,
                socket.inet_aton(DEFAULT_MULTICAST_GROUP) + socket.inet_aton(LOCALHOST),
            )
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(LOCALHOST))
            tx.sendto(b'probe', (DEFAULT_MULTICAST_GROUP, port))
            rx.settimeout(1.0)
            rx.recv(16)
        except OSError as err:
            pytest.skip(f'the kernel does not loop multicast back through 127.0.0.1: {err}')
    return port


def server_config(**overrides: object) -> ServerConfig:
    return ServerConfig(
        **{'address': LOCALHOST, 'command_port': 0, 'multicast': False, **overrides}
    )


def client_for(server: NatNetServer, **overrides: object) -> NatNetClient:
    config = server.config
    return NatNetClient(
        ClientConfig(
            **{
                'server_address': LOCALHOST,
                'command_port': server.command_port,
                'multicast': config.multicast,
                'data_port': config.data_port,
                'local_address': LOCALHOST,
                **FAST,
                **overrides,
            }
        )
    )


@contextlib.contextmanager
def running(config: ServerConfig, source: Callable = poses) -> Iterator[NatNetServer]:
    server = NatNetServer(LINKS, source, config).start()
    try:
        yield server
    finally:
        server.stop()


def receive(
    client: NatNetClient,
    seconds: float = 0.0,
    until: Callable[[list[Frame]], bool] = lambda frames: False,
) -> list[Frame]:
    """Poll for `seconds`, or until `until(frames)`, at most 5 s."""
    frames: list[Frame] = []
    end = time.monotonic() + (seconds or 5.0)
    while time.monotonic() < end and not until(frames):
        frames += client.poll(0.05)
    return frames


def test_handshake_gives_server_info_and_model_definitions() -> None:
    with running(server_config(version=V31, rate_hz=50)) as server, client_for(server) as client:
        info = client.connect(timeout=2.0)
        assert (info.app_name, info.natnet_version) == ('Motive', V31)
        assert info.clock_frequency_hz == TICKS_PER_SECOND and not info.multicast
        assert client.version == V31 and client.state is ClientState.STREAMING
        assert client.model_definitions.rigid_body_names() == {1: 'link1', 2: 'link2', 3: 'link3'}
        assert client.stats.handshakes == 1 and client.stats.decode_errors == 0
        assert len(server.clients) == 1


@pytest.mark.parametrize(
    'version, rate_hz, seconds',
    [(V31, 100.0, 1.0), (V41, 360.0, 0.5)],
    ids=['3.1 at 100 Hz', '4.1 at 360 Hz'],
)
@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
def test_unicast_frames_arrive_at_rate(version: Version, rate_hz: float, seconds: float) -> None:
    with (
        running(server_config(version=version, rate_hz=rate_hz)) as server,
        client_for(server) as client,
    ):
        client.connect(timeout=2.0)
        started = time.monotonic()
        frames = receive(client, seconds)
        elapsed = time.monotonic() - started
    numbers = [frame.frame_number for frame in frames]
    assert numbers == list(range(numbers[0], numbers[0] + len(numbers)))
    assert len(frames) == pytest.approx(elapsed * rate_hz, rel=0.1)
    assert client.stats.dropped_frames == 0
    period_ticks = TICKS_PER_SECOND / rate_hz
    exposures = [frame.camera_mid_exposure for frame in frames]
    assert (exposures[-1] - exposures[0]) / (len(frames) - 1) == pytest.approx(
        period_ticks, rel=1e-6
    )
    for frame in frames:
        assert frame.timestamp == pytest.approx((frame.frame_number) / rate_hz)
        assert [body.position for body in frame.rigid_bodies] == [
            pytest.approx((k, frame.timestamp, 0.0)) for k in (1, 2, 3)
        ]
        assert frame.rigid_bodies[2].tracking_valid == (frame.frame_number % 2 == 0)
        # sent no later than max_lag after its exposure (later frames are skipped)
        assert 0 <= frame.system_latency(TICKS_PER_SECOND) < server.config.max_lag + 0.05


def test_multicast_frames_and_handshake() -> None:
    port = multicast_port_or_skip()
    with (
        running(server_config(version=V41, multicast=True, data_port=port)) as server,
        client_for(server) as client,
    ):
        assert client.connect(timeout=2.0).multicast
        frames = receive(client, 0.5)
        assert len(frames) == pytest.approx(50, abs=8)
        assert server.clients == ()  # multicast: nobody to send to individually
    assert client.stats.decode_errors == 0 and client.stats.dropped_frames == 0


def test_dropped_frame_numbers_are_skipped_and_counted() -> None:
    dropped = {20, 21, 22, 40}
    config = server_config(version=V41, rate_hz=200, dropped_frames=dropped)
    with running(config) as server, client_for(server) as client:
        client.connect(timeout=2.0)
        frames = receive(client, until=lambda got: bool(got) and got[-1].frame_number >= 50)
    numbers = [frame.frame_number for frame in frames]
    assert numbers[0] < 20 and not dropped & set(numbers)
    assert set(range(numbers[0], numbers[-1] + 1)) - set(numbers) == dropped
    assert client.stats.dropped_frames == len(dropped)
    assert server.stats.frames_dropped == len(dropped)


def test_changed_model_list_is_fetched_again() -> None:
    with running(server_config(version=V41)) as server, client_for(server) as client:
        client.connect(timeout=2.0)
        first = client.model_definitions
        server.set_rigid_bodies([*LINKS, RigidBodyDescription('link4', 4)])
        frames = receive(client, until=lambda got: client.model_definitions is not first)
        receive(client, 0.1)
        assert client.model_definitions.rigid_body_names()[4] == 'link4'
        assert sum(frame.tracked_models_changed for frame in frames) == 1
        assert client.state is ClientState.STREAMING and client.stats.reconnects == 0


@pytest.mark.parametrize('multicast', [False, True], ids=['unicast', 'multicast'])
def test_model_definitions_are_taken_only_as_answers_on_the_command_channel(
    multicast: bool,
) -> None:
    # A decodable but wrong set (a corrupt datagram, another sender on the data path, a
    # stale answer) is never adopted: not from another port of the server's address, not
    # on the multicast data socket, not from the command port itself unasked.
    wrong = encode_packet(ModelDefinitions((RigidBodyDescription('wand', 99),)), V41)
    port = multicast_port_or_skip() if multicast else 0
    config = server_config(version=V41, multicast=multicast, data_port=port)
    with running(config) as server, client_for(server) as client:
        client.connect(timeout=2.0)
        first = client.model_definitions
        ignored = client.stats.ignored
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rogue:
            rogue.bind((LOCALHOST, 0))
            rogue.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(LOCALHOST))
            if multicast:
                rogue.sendto(wrong, (DEFAULT_MULTICAST_GROUP, port))
            else:
                (client_address,) = server.clients
                rogue.sendto(wrong, client_address)
                server._command.sendto(wrong, client_address)
        frames = receive(client, 0.3)
        assert client.model_definitions is first and len(frames) > 10
        assert client.stats.ignored >= ignored + (1 if multicast else 2)
        assert client.state is ClientState.STREAMING and client.stats.reconnects == 0


def test_an_inconsistent_model_definitions_set_is_refused_and_the_one_in_use_kept() -> None:
    with running(server_config(version=V41)) as server, client_for(server) as client:
        client.connect(timeout=2.0)
        first = client.model_definitions
        server.set_rigid_bodies([RigidBodyDescription('link1', 1), RigidBodyDescription('x', 1)])
        receive(client, 0.3)
        assert client.model_definitions is first
        assert client.stats.definitions_refused >= 2  # asked again, refused again
        assert client.definitions_problem == (
            'model definitions refused: rigid body id 1 defined twice'
        )
        assert client.state is ClientState.DESCRIBING
        server.set_rigid_bodies([*LINKS, RigidBodyDescription('link4', 4)])
        receive(client, until=lambda got: client.model_definitions is not first)
        receive(client, 0.2)  # the frame saying the models changed is answered too
        assert client.model_definitions.rigid_body_names()[4] == 'link4'
        assert client.definitions_problem == '' and client.state is ClientState.STREAMING


def test_frame_numbers_from_nowhere_that_continue_each_other_do_not_restart_the_handshake():
    with running(server_config(version=V41)) as server, client_for(server) as client:
        client.connect(timeout=2.0)
        receive(client, until=lambda got: len(got) >= 5)
        for number in (3, 4):  # back, and in sequence: a replayed pair, not a restart
            client._on_frame(Frame(number), time.monotonic())
        frames = receive(client, 0.3)
    assert len(frames) > 10 and client.stats.reconnects == 0


def test_malformed_datagrams_are_counted_never_raised() -> None:
    # a burst of 20 bad frames in a row would (rightly) look like a version change
    with (
        running(server_config(version=V41)) as server,
        client_for(server, max_decode_errors=1000) as client,
    ):
        client.connect(timeout=2.0)
        (client_address,) = server.clients
        good = encode_packet(Frame(1, rigid_bodies=tuple(poses(1, 0.0))), V41)
        huge_marker_set_count = good[:8] + struct.pack('<i', 2**31 - 1) + good[12:]
        junk = [
            b'',
            b'\x07',
            good[:-1],
            huge_marker_set_count,
            b'\x05\x00\x03\x00abc',
            struct.pack('<HH', 999, 0),
        ] * 10
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rogue:
            rogue.bind((LOCALHOST, 0))
            for datagram in junk:
                rogue.sendto(datagram, client_address)
        frames = receive(client, 0.3)
        assert len(frames) > 20  # the stream went on
        assert client.stats.decode_errors == len(junk)
        assert client.stats.reconnects == 0
        assert client.stats.last_error


def test_keepalive_holds_a_unicast_client_and_silence_loses_it() -> None:
    with running(server_config(version=V31, client_timeout=0.4)) as server:
        with client_for(server) as client:
            client.connect(timeout=2.0)
            frames = receive(client, 1.2)
            assert client.stats.reconnects == 0
            assert frames[-1].frame_number - frames[0].frame_number + 1 == len(frames)
        with client_for(server, keepalive_interval=30.0) as quiet:
            quiet.connect(timeout=2.0)
            receive(quiet, 1.2)
            # dropped by the server after 0.4 s, silent for frame_timeout, then back
            assert quiet.stats.reconnects >= 1
            assert quiet.state is not ClientState.CLOSED


def test_client_follows_a_server_restart() -> None:
    config = server_config(version=V31, first_frame_number=5000)
    with running(config) as first, client_for(first) as client:
        client.connect(timeout=2.0)
        before = receive(client, 0.3)
        port = first.command_port
        first.stop()
        with running(server_config(version=V31, command_port=port)) as second:
            after = receive(client, until=lambda got: bool(got) and got[-1].frame_number < 5000)
            after += receive(client, 0.2)
            assert second.clients
            assert client.state is ClientState.STREAMING
    assert before[-1].frame_number >= 5000
    assert after[-1].frame_number < 5000
    assert client.stats.reconnects >= 1


@pytest.mark.parametrize('multicast', [False, True], ids=['unicast', 'multicast'])
def test_client_follows_a_version_change(multicast: bool) -> None:
    port = multicast_port_or_skip() if multicast else 0
    old = server_config(
        version=V31, multicast=multicast, data_port=port, first_frame_number=100_000
    )
    with running(old) as first, client_for(first) as client:
        client.connect(timeout=2.0)
        assert receive(client, 0.2) and client.version == V31
        port_command = first.command_port
        first.stop()
        new = server_config(
            version=V41, multicast=multicast, data_port=port, command_port=port_command
        )
        with running(new):
            frames = receive(client, until=lambda got: client.version == V41 and len(got) > 20)
    assert client.version == V41 and client.stats.reconnects >= 1
    assert frames[-1].frame_number < 100_000
    assert client.model_definitions.rigid_body_ids() == {'link1': 1, 'link2': 2, 'link3': 3}


def test_server_answers_echo_frame_rate_and_unknown_requests() -> None:
    with (
        running(server_config(version=V41, rate_hz=120)) as server,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock,
    ):
        sock.settimeout(2.0)
        address = (LOCALHOST, server.command_port)

        def ask(message: object) -> object:
            sock.sendto(encode_packet(message, V41), address)
            return decode_packet(sock.recv(70_000), V41)

        echo = ask(EchoRequest(123456))
        assert isinstance(echo, EchoResponse) and echo.request_timestamp == 123456
        assert abs(echo.received_timestamp - time.monotonic_ns()) < TICKS_PER_SECOND
        rate = ask(Request('FrameRate'))
        assert isinstance(rate, Response) and struct.unpack('<f', rate.payload) == (120.0,)
        assert isinstance(ask(Request('StartRecording')), UnrecognizedRequest)
        sock.sendto(b'\x01\x00\xff\xff', address)
        assert isinstance(ask(EchoRequest(1)), EchoResponse)  # still serving
        assert server.stats.bad_packets == 1


def test_connect_times_out_without_a_server_and_poll_keeps_trying() -> None:
    client = NatNetClient(
        ClientConfig(
            server_address=LOCALHOST,
            command_port=free_udp_port(),
            multicast=False,
            local_address=LOCALHOST,
            **FAST,
        )
    )
    with client:
        started = time.monotonic()
        with pytest.raises(TimeoutError, match='no NatNet handshake'):
            client.connect(timeout=0.3)
        assert time.monotonic() - started == pytest.approx(0.3, abs=0.1)
        assert client.poll(0.1) == []
        assert client.state is ClientState.CONNECTING and client.stats.frames == 0


def test_failing_pose_source_skips_frames_not_the_clock() -> None:
    def flaky(frame_number: int, timestamp: float) -> list[RigidBody]:
        if frame_number % 5 == 0:
            raise RuntimeError('physics blew up')
        return poses(frame_number, timestamp)

    with (
        running(server_config(version=V31, rate_hz=200), flaky) as server,
        client_for(server) as client,
    ):
        client.connect(timeout=2.0)
        frames = receive(client, 0.5)
    assert frames and all(frame.frame_number % 5 for frame in frames)
    assert server.stats.pose_errors >= 15
    assert client.stats.dropped_frames >= 15


@pytest.mark.parametrize(
    'overrides', [{'rate_hz': 0.0}, {'rate_hz': 361.0}, {'version': Version(2, 9)}]
)
def test_server_config_is_validated(overrides: dict) -> None:
    with pytest.raises(ValueError):
        ServerConfig(**overrides)
