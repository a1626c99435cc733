"""A poll-driven NatNet client: handshake, model definitions, frames, recovery.

Drive it from one thread: `connect()` once (optional: `poll()` handshakes by itself), then
`poll(timeout)` in a loop. The client re-handshakes by itself when frames stop for
`frame_timeout`, when `max_decode_errors` frames in a row fail to decode (the server changed
its bitstream), or when frame numbers go backwards (the server restarted: a new sequence,
believed once RESTART_FRAMES frames in a row continue it); frames are always decoded with the
NatNet version the server last announced. Malformed datagrams are counted in `stats` and
logged, never raised.

Multicast: frames arrive on a data socket bound to `data_port` and joined to the group.
Unicast: the server sends frames to the command socket the client connected from, and the
client sends keep-alives. The server's answer decides: when Motive announces a different mode,
group or data port than configured, the client follows it and says so at WARN (and why no
frames can arrive, when it cannot follow).

Trust: server info and model definitions are taken only from the command channel (from the
server's command port to the socket the client sends its requests from), server info only as the
answer to a connect request and only well-formed (a bitstream this codec knows, a clock
frequency, a multicast group and port when multicast), model definitions only as the answer
to a model request and only a consistent set (`ModelDefinitions.problem`): anything else is
ignored and counted, an inconsistent set is refused (`definitions_problem`) and asked for
again, and the set in use is kept until a consistent one replaces it. A server streaming a
bitstream this client cannot decode is refused with one ERROR line naming the version
(state `refused`; it asks again every `refused_retry` seconds).
"""

from __future__ import annotations

import enum
import ipaddress
import logging
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.frame import Frame
from swimmer_driver.natnet.messages import (
    Connect,
    Disconnect,
    KeepAlive,
    Message,
    MessageId,
    RequestModelDef,
    ServerInfo,
)
from swimmer_driver.natnet.model_def import ModelDefinitions
from swimmer_driver.natnet.packet import decode_packet, encode_packet, peek_message_id
from swimmer_driver.natnet.sockets import (
    ANY_ADDRESS,
    DEFAULT_COMMAND_PORT,
    DEFAULT_DATA_PORT,
    DEFAULT_MULTICAST_GROUP,
    MAX_DATAGRAM,
    join_multicast,
    udp_socket,
)
from swimmer_driver.natnet.version import NEWEST_VERSION, Version, layout_of

log = logging.getLogger(__name__)

CLIENT_NAME = 'swimmer_driver'
CLIENT_NATNET_VERSION = NEWEST_VERSION  # the newest bitstream this client decodes
MAX_PACKETS_PER_DRAIN = 1000  # bound the work of one poll under a flood
MAX_FRAME_GAP = 100_000  # frames a stream may skip and still be the same stream
RESTART_FRAMES = 5  # frames in a row that continue a new sequence before it is believed


class ClientState(enum.Enum):
    """Where the client is in its handshake."""

    CLOSED = 'closed'
    CONNECTING = 'connecting'  # sending NAT_CONNECT until NAT_SERVERINFO arrives
    DESCRIBING = 'describing'  # sending NAT_REQUEST_MODELDEF until NAT_MODELDEF arrives
    STREAMING = 'streaming'
    REFUSED = 'refused'  # the server streams a bitstream this client cannot decode


_RECEIVING = (ClientState.DESCRIBING, ClientState.STREAMING)  # where silence means trouble
_ASKING = (ClientState.CONNECTING, ClientState.REFUSED)  # where server info answers a connect


def _connect_message(bitstream: Version) -> Connect:
    """NAT_CONNECT as the 4.x SDK sends it: the sender block and the bitstream requested."""
    return Connect(CLIENT_NAME, CLIENT_NATNET_VERSION, CLIENT_NATNET_VERSION, False, bitstream)


@dataclass(frozen=True)
class ClientConfig:
    """Where the server is and how patient to be with it (times in seconds)."""

    server_address: str = '127.0.0.1'
    command_port: int = DEFAULT_COMMAND_PORT
    data_port: int = DEFAULT_DATA_PORT  # multicast only; 0 picks a free port
    multicast: bool = True
    multicast_group: str = DEFAULT_MULTICAST_GROUP
    local_address: str = ANY_ADDRESS  # interface to bind and to join the group on
    retry_interval: float = 0.5  # between NAT_CONNECT / NAT_REQUEST_MODELDEF attempts
    keepalive_interval: float = 1.0  # unicast
    frame_timeout: float = 2.0  # no frames for this long: handshake again
    max_decode_errors: int = 5  # consecutive undecodable frames: handshake again
    bitstream_version: Version = CLIENT_NATNET_VERSION  # asked for in NAT_CONNECT
    refused_retry: float = 5.0  # between connect requests to a server whose bitstream is unknown


@dataclass
class ClientStats:
    """What the client has seen since it was created."""

    packets: int = 0  # datagrams received
    frames: int = 0  # frames decoded
    decode_errors: int = 0  # datagrams that failed to decode
    dropped_frames: int = 0  # frame numbers missing from the stream
    ignored: int = 0  # datagrams not used: foreign senders, frames before any server info
    handshakes: int = 0  # server infos adopted
    refused: int = 0  # server infos refused: malformed, or a bitstream this codec cannot read
    definitions_refused: int = 0  # model definitions answered that were inconsistent
    reconnects: int = 0  # handshakes restarted after the stream stopped, broke or restarted
    socket_errors: int = 0
    last_error: str = ''


class NatNetClient:
    """Receives frames from Motive (or `NatNetServer`) over NatNet/UDP."""

    def __init__(self, config: ClientConfig = ClientConfig()) -> None:
        self.config = config
        self.stats = ClientStats()
        self.server_info: ServerInfo | None = None
        self.model_definitions: ModelDefinitions | None = None
        self.definitions_problem = ''  # why the last model definitions answered were refused
        self.state = ClientState.CLOSED
        self._command: socket.socket | None = None
        self._data: socket.socket | None = None
        self._server_ip = ''
        self._pending: list[Frame] = []
        self._next_request = 0.0
        self._next_keepalive = 0.0
        self._last_frame_time = 0.0
        self._last_frame_number: int | None = None
        self._consecutive_errors = 0
        self._jump: tuple[int, int] | None = None  # a new sequence: (last number, frames)
        self._refused_version: Version | None = None
        self._multicast = config.multicast  # the mode, group and port followed (the server's)
        self._group = config.multicast_group
        self._port = config.data_port

    @property
    def multicast(self) -> bool:
        """Whether frames are received by multicast (the server's announced mode once known)."""
        return self._multicast

    @property
    def version(self) -> Version | None:
        """The bitstream version frames are decoded with (from the last server info)."""
        return self.server_info.natnet_version if self.server_info else None

    @property
    def data_port(self) -> int:
        """The bound multicast data port (useful when configured as 0); opens the sockets."""
        self.open()
        return self._data.getsockname()[1] if self._data else 0

    def open(self) -> None:
        """Create the sockets (idempotent); OSError if they cannot be bound."""
        if self._command is not None:
            return
        config = self.config
        self._server_ip = socket.gethostbyname(config.server_address)
        self._command = udp_socket(config.local_address, 0)
        self._multicast, self._group, self._port = (
            config.multicast,
            config.multicast_group,
            config.data_port,
        )
        if config.multicast:
            try:
                self._data = self._multicast_socket(self._group, self._port)
            except OSError:
                self.close()
                raise

    def _multicast_socket(self, group: str, port: int) -> socket.socket:
        sock = udp_socket(ANY_ADDRESS, port, reuse=True)
        try:
            join_multicast(sock, group, self.config.local_address)
        except OSError:
            sock.close()
            raise
        return sock

    def connect(self, timeout: float = 5.0) -> ServerInfo:
        """Handshake now: return once server info and model definitions have arrived.

        Frames received meanwhile are kept for the next `poll`. TimeoutError if the server
        does not answer within `timeout` seconds (the client keeps trying on later polls).
        """
        self.open()
        self._begin_handshake('connect requested')
        self._pump(time.monotonic() + timeout, lambda: self.state is ClientState.STREAMING)
        if self.state is not ClientState.STREAMING:
            raise TimeoutError(
                f'no NatNet handshake with {self.config.server_address}:'
                f'{self.config.command_port} within {timeout} s '
                f'(state {self.state.value})'
            )
        return self.server_info

    def poll(self, timeout: float = 0.0) -> list[Frame]:
        """Frames received so far, waiting up to `timeout` seconds for the first one."""
        self.open()
        if self.state is ClientState.CLOSED:
            self._begin_handshake('first poll')
        self._pump(time.monotonic() + timeout, lambda: bool(self._pending))
        frames, self._pending = self._pending, []
        return frames

    def close(self) -> None:
        """Say goodbye (unicast) and close the sockets."""
        if self._command is not None and self.server_info is not None:
            self._send(Disconnect())
        for sock in (self._command, self._data):
            if sock is not None:
                sock.close()
        self._command = self._data = None
        self.state = ClientState.CLOSED

    def __enter__(self) -> NatNetClient:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _pump(self, deadline: float, done: Callable[[], bool]) -> None:
        while True:
            self._run_timers(time.monotonic())
            self._drain(self._command)  # may replace the data socket (following the server)
            if self._data is not None:
                self._drain(self._data)
            now = time.monotonic()
            if done() or now >= deadline:
                return
            sockets = [s for s in (self._command, self._data) if s is not None]
            select.select(sockets, [], [], max(0.0, min(deadline, self._next_timer()) - now))

    def _drain(self, sock: socket.socket) -> None:
        for _ in range(MAX_PACKETS_PER_DRAIN):
            try:
                data, (ip, port) = sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                return
            except OSError as err:
                self._error('socket_errors', f'receive failed: {err}')
                return
            self.stats.packets += 1
            from_server = ip == self._server_ip
            if sock is self._command and not from_server:
                self.stats.ignored += 1
            else:
                command = sock is self._command and port == self.config.command_port
                self._handle(data, from_server, command)
            if sock is not self._command and sock is not self._data:
                return  # the data socket was replaced while draining it

    def _handle(self, data: bytes, from_server: bool = True, command: bool = True) -> None:
        """One datagram from the server's address or not; `command`: it came from the
        server's command port to the command socket, the channel that answers requests."""
        is_frame = peek_message_id(data) == MessageId.FRAME_OF_DATA
        if not is_frame and not from_server:
            # Multicast frames may come from any of the server's interfaces; what configures
            # the client comes from the server it connected to, or is ignored.
            self.stats.ignored += 1
            return
        if is_frame and self.version is None:
            # Nothing decodes frames before the server has said which bitstream it streams.
            self.stats.ignored += 1
            return
        try:
            message = decode_packet(data, self.version or CLIENT_NATNET_VERSION)
        except NatNetError as err:
            self._error('decode_errors', str(err))
            if is_frame:
                self._consecutive_errors += 1
                if (
                    self._consecutive_errors >= self.config.max_decode_errors
                    and self.state is not ClientState.CONNECTING
                ):
                    self._begin_handshake(f'{self._consecutive_errors} frames failed to decode')
            return
        if not (is_frame or command):  # configuring, but not on the channel that answers
            self.stats.ignored += 1
            return
        self._dispatch(message)

    def _dispatch(self, message: Message) -> None:
        now = time.monotonic()
        if isinstance(message, Frame):
            self._on_frame(message, now)
        elif isinstance(message, ServerInfo) and self.state in _ASKING:
            self._on_server_info(message, now)
        elif isinstance(message, ModelDefinitions) and self.state is ClientState.DESCRIBING:
            self._on_definitions(message)
        else:
            self.stats.ignored += 1

    def _on_definitions(self, definitions: ModelDefinitions) -> None:
        """The answer to a model request: adopted when consistent, else refused (and asked
        for again by the retry timer), the set in use kept."""
        problem = definitions.problem()
        if problem:
            message = f'model definitions refused: {problem}'
            if message != self.definitions_problem:
                log.error('NatNet %s (asking again)', message)
            self.definitions_problem = message
            self._error('definitions_refused', message)
            return
        self.model_definitions, self.definitions_problem = definitions, ''
        self.state = ClientState.STREAMING
        log.info('NatNet streaming: %d rigid bodies defined', len(definitions.rigid_bodies))

    def refresh_definitions(self, reason: str) -> None:
        """Ask the server for its model definitions again (when streaming), e.g. because the
        frames stream rigid bodies the definitions in use do not define."""
        if self.state is ClientState.STREAMING:
            log.warning('NatNet model definitions requested again: %s', reason)
            self.state = ClientState.DESCRIBING
            self._request(RequestModelDef(), time.monotonic())

    def _on_server_info(self, info: ServerInfo, now: float) -> None:
        try:
            layout_of(info.natnet_version)
        except NatNetError:
            self._refuse(info, now)
            return
        problem = _malformed(info)
        if problem:
            self._error('refused', f'server info refused: {problem}')
            return
        self._refused_version = None
        self._follow(info)
        log.info(
            'NatNet server %s %s streaming NatNet %s',
            info.app_name,
            info.app_version,
            info.natnet_version,
        )
        self.server_info = info
        self.stats.handshakes += 1
        self._consecutive_errors = 0
        self.state = ClientState.DESCRIBING
        self._last_frame_time = now
        self._request(RequestModelDef(), now)

    def _refuse(self, info: ServerInfo, now: float) -> None:
        """One ERROR line per refused version; ask again now and then (Motive's streaming
        settings may change)."""
        self.stats.refused += 1
        message = (
            f'NatNet server {info.app_name} {info.app_version} streams NatNet '
            f'{info.natnet_version}, which this client cannot decode (it reads 3.x and 4.0 to '
            f'{CLIENT_NATNET_VERSION.major}.{CLIENT_NATNET_VERSION.minor}): not streaming'
        )
        self.stats.last_error = message
        if self._refused_version != info.natnet_version:
            self._refused_version = info.natnet_version
            log.error('%s', message)
        self.state = ClientState.REFUSED
        self._next_request = now + self.config.refused_retry

    def _follow(self, info: ServerInfo) -> None:
        """Receive the way the server announces it streams: multicast to its group and data
        port, or unicast to the command socket."""
        if not info.multicast:
            if self._multicast:
                log.warning(
                    'NatNet server streams unicast, configured multicast %s:%d: following the '
                    'server (frames on the command socket, keep-alives sent)',
                    self._group,
                    self._port,
                )
                if self._data is not None:
                    self._data.close()
                self._data, self._multicast = None, False
            return
        wanted = (info.multicast_group, info.data_port)
        if self._multicast and (self._group, self._port) == wanted:
            return
        was = f'multicast {self._group}:{self._port}' if self._multicast else 'unicast'
        try:
            sock = self._multicast_socket(*wanted)
        except OSError as err:
            message = (
                f'NatNet server streams multicast to {wanted[0]}:{wanted[1]}, configured '
                f'{was}, and that group cannot be joined ({err}): no frames will arrive'
            )
            log.warning('%s', message)
            self._error('socket_errors', message)
            return
        log.warning(
            'NatNet server streams multicast to %s:%d, configured %s: following the server',
            *wanted,
            was,
        )
        if self._data is not None:
            self._data.close()
        self._data, self._multicast = sock, True
        self._group, self._port = wanted

    def _on_frame(self, frame: Frame, now: float) -> None:
        self._consecutive_errors = 0
        self._last_frame_time = now
        number, last = frame.frame_number, self._last_frame_number
        if last is None or last < number <= last + MAX_FRAME_GAP:
            if last is not None:
                self.stats.dropped_frames += number - last - 1
            self._last_frame_number, self._jump = number, None
        else:
            # A frame number that does not continue the stream is a new sequence only when
            # RESTART_FRAMES frames in a row continue it: corrupt numbers, even two that
            # continue each other, must not restart the handshake.
            jump = self._jump
            frames = jump[1] + 1 if jump and jump[0] < number <= jump[0] + MAX_FRAME_GAP else 1
            self._jump = number, frames
            if frames > RESTART_FRAMES:
                self._jump = None
                if number < last:
                    self._begin_handshake(f'frame number went back from {last} to {number}')
                self._last_frame_number = number
        if frame.tracked_models_changed and self.state is ClientState.STREAMING:
            self.state = ClientState.DESCRIBING
            self._request(RequestModelDef(), now)
        self.stats.frames += 1
        self._pending.append(frame)

    def _begin_handshake(self, reason: str) -> None:
        """Start over with NAT_CONNECT; frame numbers are not compared across the restart."""
        if self.state is not ClientState.CLOSED:
            self.stats.reconnects += 1
            log.warning('NatNet handshake again: %s', reason)
        self.state = ClientState.CONNECTING
        self._last_frame_number = None
        self._jump = None
        self._request(_connect_message(self.config.bitstream_version), time.monotonic())

    def _run_timers(self, now: float) -> None:
        config = self.config
        if self.state in _ASKING and now >= self._next_request:
            self._send(_connect_message(config.bitstream_version))
            retry = config.refused_retry if self.state is ClientState.REFUSED else None
            self._next_request = now + (retry or config.retry_interval)
        elif self.state is ClientState.DESCRIBING and now >= self._next_request:
            self._request(RequestModelDef(), now)
        if self.state in _RECEIVING and now - self._last_frame_time > config.frame_timeout:
            self._begin_handshake(f'no frames for {config.frame_timeout} s ({self._mode()})')
        if self._keeps_alive() and now >= self._next_keepalive:
            self._send(KeepAlive())
            self._next_keepalive = now + config.keepalive_interval

    def _next_timer(self) -> float:
        due = []
        if self.state in (*_ASKING, ClientState.DESCRIBING):
            due.append(self._next_request)
        if self.state in _RECEIVING:
            due.append(self._last_frame_time + self.config.frame_timeout)
        if self._keeps_alive():
            due.append(self._next_keepalive)
        return min(due, default=float('inf'))

    def _keeps_alive(self) -> bool:
        return not self._multicast and self.version is not None

    def _mode(self) -> str:
        """How frames are expected, for the warning when none arrive."""
        if self._multicast:
            return f'listening for multicast {self._group}:{self._port}'
        return 'listening for unicast on the command socket, sending keep-alives'

    def _request(self, message: Message, now: float) -> None:
        self._send(message)
        self._next_request = now + self.config.retry_interval

    def _send(self, message: Message) -> None:
        packet = encode_packet(message, self.version or CLIENT_NATNET_VERSION)
        try:
            self._command.sendto(packet, (self._server_ip, self.config.command_port))
        except OSError as err:
            self._error('socket_errors', f'send {type(message).__name__} failed: {err}')

    def _error(self, counter: str, message: str) -> None:
        setattr(self.stats, counter, getattr(self.stats, counter) + 1)
        self.stats.last_error = message
        log.debug('NatNet client: %s', message)


def _malformed(info: ServerInfo) -> str:
    """What makes a decodable server info unusable ('' if nothing): a corrupt datagram
    decodes as often as not, and adopting one would re-handshake or re-route the stream."""
    if info.clock_frequency_hz <= 0:
        return f'clock frequency {info.clock_frequency_hz} Hz'
    if info.multicast and not ipaddress.IPv4Address(info.multicast_group).is_multicast:
        return f'multicast group {info.multicast_group} is not a multicast address'
    if info.multicast and info.data_port == 0:
        return 'multicast data port 0'
    if not info.app_name.isprintable():
        return f'application name {info.app_name!r}'
    return ''
