"""A Motive-like NatNet server for the simulated pool.

It answers what Motive answers on its command port: connect (the NatNet 4.x sender block or
a 3.x "Ping"), model-definition, frame, keep-alive, echo, and the 'FrameRate',
'AnalogSamplesPerMocapFrame' and 'Bitstream' commands, tolerating the trailing NUL the SDK's
sample clients append; anything else gets NAT_UNRECOGNIZED_REQUEST with Motive's 264-byte
payload. Multicast frames leave from the data port when it is free, as Motive's do. It
streams frames at a fixed rate against absolute deadlines, either to the
unicast clients that connected or to a multicast group. Poses come from a callable; the
server adds nothing to them (noise, occlusion and physics belong to the simulation).

Unicast frames go to the address each client connected from, i.e. its command socket (where
the NatNet SDK's sample clients also read unicast frames); a unicast client that sends
nothing (no keep-alive) for `client_timeout` seconds is dropped. Tick stamps are
time.monotonic_ns(), announced as a 1 GHz clock.
"""

from __future__ import annotations

import logging
import select
import socket
import threading
import time
from collections.abc import Callable, Container, Sequence
from dataclasses import dataclass

from swimmer_driver.natnet.buffer import FLOAT32, INT32
from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.frame import FRAME_MODELS_CHANGED, Frame, RigidBody
from swimmer_driver.natnet.messages import (
    SENDER_BLOCK_SIZE,
    Connect,
    Disconnect,
    Discovery,
    EchoRequest,
    EchoResponse,
    KeepAlive,
    Message,
    Request,
    RequestFrameOfData,
    RequestModelDef,
    Response,
    ServerInfo,
    UnrecognizedRequest,
)
from swimmer_driver.natnet.model_def import ModelDefinitions, RigidBodyDescription
from swimmer_driver.natnet.packet import decode_packet, encode_packet, trim_trailing_nuls
from swimmer_driver.natnet.sockets import (
    DEFAULT_COMMAND_PORT,
    DEFAULT_DATA_PORT,
    DEFAULT_MULTICAST_GROUP,
    MAX_DATAGRAM,
    send_multicast_from,
    udp_socket,
)
from swimmer_driver.natnet.version import SUPPORTED_VERSIONS, Version
from swimmer_model.thread_priority import raise_thread_priority

log = logging.getLogger(__name__)

DEFAULT_RATE_HZ = 100.0
MAX_RATE_HZ = 360.0
TICKS_PER_SECOND = 1_000_000_000
FRAME_RATE_REQUEST = 'FrameRate'
ANALOG_SAMPLES_REQUEST = 'AnalogSamplesPerMocapFrame'  # Motive answers 0 without analog devices
BITSTREAM_REQUEST = 'Bitstream'  # Motive answers 'Bitstream,<major>.<minor>'
UNRECOGNIZED_PAYLOAD = bytes(SENDER_BLOCK_SIZE)  # Motive's NAT_UNRECOGNIZED_REQUEST carries 264
COMMAND_POLL_S = 0.05  # how often the command thread checks for stop

PoseSource = Callable[[int, float], Sequence[RigidBody]]
"""(frame number, timestamp in s) -> rigid body poses (Motive frame: Y-up, metres)."""


@dataclass(frozen=True)
class ServerConfig:
    """How the server binds, announces itself and streams."""

    version: Version = Version(4, 1)  # bitstream of frames and model definitions
    rate_hz: float = DEFAULT_RATE_HZ
    address: str = '127.0.0.1'  # command socket and multicast interface
    command_port: int = DEFAULT_COMMAND_PORT  # 0: a free port (see NatNetServer.command_port)
    data_port: int = DEFAULT_DATA_PORT  # multicast destination port, announced in server info
    multicast: bool = True
    multicast_group: str = DEFAULT_MULTICAST_GROUP
    multicast_ttl: int = 1
    app_name: str = 'Motive'
    app_version: Version = Version(3, 1)
    first_frame_number: int = 0
    dropped_frames: Container[int] = frozenset()  # frame numbers never sent
    client_timeout: float = 5.0  # s of silence before a unicast client is dropped
    max_lag: float = 0.1  # s behind schedule before frames are skipped to catch up

    def __post_init__(self) -> None:
        if not 0.0 < self.rate_hz <= MAX_RATE_HZ:
            raise ValueError(f'rate {self.rate_hz} Hz outside (0, {MAX_RATE_HZ}]')
        if self.version not in SUPPORTED_VERSIONS:
            raise ValueError(f'NatNet {self.version} is not one of {SUPPORTED_VERSIONS}')


@dataclass
class ServerStats:
    """Counters; read them from any thread."""

    frames_sent: int = 0
    frames_dropped: int = 0  # configured drops
    frames_skipped: int = 0  # behind schedule by more than max_lag
    requests: int = 0
    unrecognized: int = 0  # requests answered NAT_UNRECOGNIZED_REQUEST
    bad_packets: int = 0
    pose_errors: int = 0  # the pose callable raised
    send_errors: int = 0


class NatNetServer:
    """Streams `poses(frame_number, timestamp)` for the given rigid bodies; start() / stop()."""

    def __init__(
        self,
        rigid_bodies: Sequence[RigidBodyDescription],
        poses: PoseSource,
        config: ServerConfig = ServerConfig(),
    ) -> None:
        self.config = config
        self.stats = ServerStats()
        self._poses = poses
        self._lock = threading.Lock()
        self._model_definitions = b''
        self._models_changed = False
        self.set_rigid_bodies(rigid_bodies)
        self._clients: dict[tuple[str, int], float] = {}  # address -> last heard (monotonic s)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._last_frame = b''
        # No SO_REUSEADDR: a second server on a taken command port must fail, not share it.
        self._command = udp_socket(config.address, config.command_port)
        try:
            self._data = self._data_socket(config)
            if config.multicast:
                send_multicast_from(self._data, config.address, config.multicast_ttl)
        except OSError:
            self._command.close()
            raise
        self._server_info = encode_packet(
            ServerInfo(
                app_name=config.app_name,
                app_version=config.app_version,
                natnet_version=config.version,
                clock_frequency_hz=TICKS_PER_SECOND,
                data_port=config.data_port,
                multicast=config.multicast,
                multicast_group=config.multicast_group,
            ),
            config.version,
        )

    @staticmethod
    def _data_socket(config: ServerConfig) -> socket.socket:
        """Multicast leaves from the data port, as Motive's does, when that port is free on
        the interface; otherwise (another server or a client holds it) from any port."""
        if config.multicast:
            try:
                return udp_socket(config.address, config.data_port, reuse=True)
            except OSError:
                log.info('data port %d is taken: multicast from another port', config.data_port)
        return udp_socket(config.address, 0)

    @property
    def data_source_port(self) -> int:
        """The port frames leave from."""
        return self._data.getsockname()[1]

    @property
    def command_port(self) -> int:
        """The bound command port (useful when configured as 0)."""
        return self._command.getsockname()[1]

    @property
    def clients(self) -> tuple[tuple[str, int], ...]:
        """Addresses of the unicast clients frames are sent to."""
        with self._lock:
            return tuple(self._clients)

    def set_rigid_bodies(self, rigid_bodies: Sequence[RigidBodyDescription]) -> None:
        """Replace the model definitions; the next frame says so (tracked models changed),
        as Motive's do when assets are added or removed."""
        packet = encode_packet(ModelDefinitions(tuple(rigid_bodies)), self.config.version)
        with self._lock:
            self._models_changed = bool(self._model_definitions)
            self._model_definitions = packet

    def start(self) -> NatNetServer:
        """Start answering commands and streaming."""
        for target in (self._serve_commands, self._stream):
            thread = threading.Thread(
                target=target, name=f'natnet-server-{target.__name__}', daemon=True
            )
            thread.start()
            self._threads.append(thread)
        return self

    def stop(self) -> None:
        """Stop both threads and close the sockets."""
        self._stop.set()
        for thread in self._threads:
            thread.join()
        self._command.close()
        self._data.close()

    def __enter__(self) -> NatNetServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _serve_commands(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._command], [], [], COMMAND_POLL_S)
            if not ready:
                continue
            try:
                data, address = self._command.recvfrom(MAX_DATAGRAM)
            except OSError:
                continue
            try:
                request = decode_packet(trim_trailing_nuls(data), self.config.version)
            except NatNetError as err:
                self.stats.bad_packets += 1
                log.debug('bad command packet from %s: %s', address, err)
                continue
            self.stats.requests += 1
            reply = self._answer(request, address)
            if reply:
                self._send(self._command, reply, address)

    def _answer(self, request: Message, address: tuple[str, int]) -> bytes:
        """The packet to send back, or b"" for none."""
        now = time.monotonic()
        if isinstance(request, Discovery):
            return self._server_info
        if isinstance(request, Connect):
            if not self.config.multicast:
                with self._lock:
                    self._clients[address] = now
            return self._server_info
        if isinstance(request, KeepAlive):
            with self._lock:
                if address in self._clients:
                    self._clients[address] = now
            return b''
        if isinstance(request, Disconnect):
            with self._lock:
                self._clients.pop(address, None)
            return b''
        if isinstance(request, RequestModelDef):
            with self._lock:
                return self._model_definitions
        if isinstance(request, RequestFrameOfData):
            return self._last_frame
        if isinstance(request, EchoRequest):
            return encode_packet(
                EchoResponse(request.timestamp, time.monotonic_ns()), self.config.version
            )
        if isinstance(request, Request):
            answer = self._command_answer(request.command.strip())
            if answer is not None:
                return encode_packet(Response(answer), self.config.version)
        self.stats.unrecognized += 1
        return encode_packet(UnrecognizedRequest(UNRECOGNIZED_PAYLOAD), self.config.version)

    def _command_answer(self, command: str) -> bytes | None:
        """The NAT_RESPONSE payload of a text command, None for one Motive would not know."""
        if command == FRAME_RATE_REQUEST:
            return FLOAT32.pack(self.config.rate_hz)
        if command == ANALOG_SAMPLES_REQUEST:
            return INT32.pack(0)
        if command == BITSTREAM_REQUEST:
            version = self.config.version
            return f'{BITSTREAM_REQUEST},{version.major}.{version.minor}'.encode() + b'\0'
        return None

    def _stream(self) -> None:
        # Motive streams on its own machine whatever the control PC does: the simulated one
        # gets the priority the system grants, or a busy stack would make its frames late.
        raise_thread_priority()
        config = self.config
        period_ns = TICKS_PER_SECOND / config.rate_hz
        max_lag_ns = config.max_lag * TICKS_PER_SECOND
        start_ns = time.monotonic_ns()
        index = 0
        while True:
            deadline_ns = start_ns + round(index * period_ns)
            if self._stop.wait(max(0.0, (deadline_ns - time.monotonic_ns()) / TICKS_PER_SECOND)):
                return
            lag_ns = time.monotonic_ns() - deadline_ns
            if lag_ns > max_lag_ns:
                skipped = int(lag_ns // period_ns)
                self.stats.frames_skipped += skipped
                index += skipped
                continue
            frame_number = config.first_frame_number + index
            if frame_number in config.dropped_frames:
                self.stats.frames_dropped += 1
            else:
                self._send_frame(frame_number, index / config.rate_hz, deadline_ns)
            index += 1

    def _send_frame(self, frame_number: int, timestamp: float, exposure_ns: int) -> None:
        received_ns = time.monotonic_ns()
        with self._lock:
            params = FRAME_MODELS_CHANGED if self._models_changed else 0
            self._models_changed = False
        try:
            bodies = tuple(self._poses(frame_number, timestamp))
            frame = Frame(
                frame_number,
                rigid_bodies=bodies,
                timestamp=timestamp,
                camera_mid_exposure=exposure_ns,
                camera_data_received=received_ns,
                transmit=time.monotonic_ns(),
                params=params,
            )
            packet = encode_packet(frame, self.config.version)
        except Exception:  # a failing simulation must not stop the clock
            self.stats.pose_errors += 1
            log.exception('no frame %d from the pose source', frame_number)
            return
        self._last_frame = packet
        if self.config.multicast:
            targets = [(self.config.multicast_group, self.config.data_port)]
        else:
            targets = self._live_clients()
        for target in targets:
            self._send(self._data, packet, target)
        self.stats.frames_sent += 1

    def _live_clients(self) -> list[tuple[str, int]]:
        oldest = time.monotonic() - self.config.client_timeout
        with self._lock:
            for address in [a for a, heard in self._clients.items() if heard < oldest]:
                log.info('dropping silent NatNet client %s', address)
                del self._clients[address]
            return list(self._clients)

    def _send(self, sock: socket.socket, packet: bytes, address: tuple[str, int]) -> None:
        try:
            sock.sendto(packet, address)
        except OSError as err:
            self.stats.send_errors += 1
            log.debug('send to %s failed: %s', address, err)
