"""Simulated RF module + DSM receiver: MULTI frames in, simulated servo commands out.

`SimReceiver` is the behaviour, a pure state machine driven with explicit times: it decodes
the byte stream as the module would, follows frames of the protocol, sub-protocol and RX
number it is bound to, turns their channels into servo commands through a channel map (the
rig's real servos, `sim.rig.RigWiring`, or a calibration), and goes to failsafe when frames
stop for `failsafe_timeout` (hold the last command, or return to neutral).

Binding: a receiver bound to an RX number follows only frames of that number. One never
bound (`rx_num=None`, as after power-up with its bind plug in) ignores every normal frame,
so its servos hold where they are, until a frame with the bind bit arrives: it binds to that
frame's RX number and answers with its bind response. With `telemetry` the module reports
on its serial line as MULTI telemetry (`servo.telemetry`): a status every STATUS_PERIOD
while frames arrive (binding in progress while bind frames do) and the receiver's bind
response.

`SimTransmitter` is the transport: a thread that holds a pseudo-terminal (the driver opens
its slave path) or listens on 127.0.0.1 (the driver opens socket://127.0.0.1:PORT) and feeds
the bytes to a `SimReceiver`. No ROS: it runs in a plain process next to a simulated pool.
"""

from __future__ import annotations

import enum
import os
import selectors
import socket
import threading
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from swimmer_driver.servo.multi import (
    DEFAULT_DSM_SUB_PROTOCOL,
    PROTOCOL_DSM,
    DsmSubProtocol,
    MultiFrame,
    MultiStreamDecoder,
)
from swimmer_driver.servo.telemetry import (
    DSM_BIND_RESPONSE_LENGTH,
    StatusFlags,
    TelemetryType,
    encode_telemetry,
    status_payload,
)
from swimmer_driver.sim.row_file import raise_error
from swimmer_driver.sim.servos import HS5685MH, ServoBank, ServoErrors, ServoParams
from swimmer_model.thread_priority import raise_thread_priority

FAILSAFE_TIMEOUT = 0.1
"""Seconds without a frame before the receiver goes to failsafe."""
POLL_INTERVAL = 0.005
"""Longest wait of the transport thread [s]: bounds failsafe detection latency."""
LOOPBACK = '127.0.0.1'
STATUS_PERIOD = 0.5
"""Seconds between the module's status telemetry messages while frames arrive."""
_READ_SIZE = 4096

FrameCallback = Callable[[MultiFrame, float], None]
"""Called with each frame the receiver follows and its arrival time [s]."""
TelemetrySink = Callable[[bytes], None]
"""Receives the module's telemetry bytes, to send back on the serial line."""


class ChannelMap(Protocol):
    """Joint names and the shaft angles [rad] the servos take for 16 channel values."""

    names: tuple[str, ...]

    def channels_to_angles(self, channels: Sequence[int]) -> np.ndarray: ...


class FailsafeMode(enum.StrEnum):
    """What the servos do when frames stop."""

    HOLD = 'hold'  # keep the last command
    NEUTRAL = 'neutral'  # go to 0 rad


@dataclass
class ReceiverCounters:
    frames: int = 0  # frames followed
    ignored: int = 0  # well-formed frames not for this receiver (binding, other protocol)
    failsafes: int = 0  # times frames stopped
    binds: int = 0  # times the receiver bound to a module


class SimReceiver:
    """The module and the bound DSM receiver as one state machine; times in seconds."""

    def __init__(
        self,
        calibration: ChannelMap,
        servos: ServoBank,
        *,
        failsafe: FailsafeMode = FailsafeMode.NEUTRAL,
        failsafe_timeout: float = FAILSAFE_TIMEOUT,
        protocol: int = PROTOCOL_DSM,
        sub_protocol: int = DEFAULT_DSM_SUB_PROTOCOL,
        rx_num: int | None = 0,
        on_frame: FrameCallback | None = None,
        telemetry: TelemetrySink | None = None,
    ) -> None:
        if servos.names != calibration.names:
            raise ValueError(f'servos {servos.names} do not match joints {calibration.names}')
        if not failsafe_timeout > 0:
            raise ValueError(f'failsafe timeout must be positive, got {failsafe_timeout}')
        self.calibration = calibration
        self.servos = servos
        self.failsafe = FailsafeMode(failsafe)
        self.failsafe_timeout = failsafe_timeout
        self.protocol = protocol
        self.sub_protocol = sub_protocol
        self.rx_num = rx_num
        self.decoder = MultiStreamDecoder()
        self.counters = ReceiverCounters()
        self.last_frame: MultiFrame | None = None
        self.last_frame_time: float | None = None
        self.failsafe_since: float | None = None
        self._on_frame = on_frame
        self._telemetry = telemetry
        self._last_input: float | None = None  # any frame, bound or not
        self._binding_since: float | None = None
        self._last_status: float | None = None

    @property
    def bound(self) -> bool:
        return self.rx_num is not None

    @property
    def in_failsafe(self) -> bool:
        return self.failsafe_since is not None

    def _follows(self, frame: MultiFrame) -> bool:
        # AUTO makes the module pick the receiver's own DSM variant.
        return (
            not frame.bind
            and self.bound
            and frame.protocol == self.protocol
            and frame.rx_num == self.rx_num
            and frame.sub_protocol in (self.sub_protocol, DsmSubProtocol.AUTO)
        )

    def _bind(self, frame: MultiFrame, now: float) -> None:
        """A bind frame: the module is binding; a listening receiver binds and answers."""
        if self._binding_since is None:
            self._binding_since = now
        if self.bound or frame.protocol != self.protocol:
            return
        self.rx_num = frame.rx_num
        self.counters.binds += 1
        self._send(TelemetryType.DSM_BIND, bytes(DSM_BIND_RESPONSE_LENGTH))

    def _send(self, kind: TelemetryType, payload: bytes) -> None:
        if self._telemetry is not None:
            self._telemetry(encode_telemetry(kind, payload))

    def _status(self, now: float) -> None:
        """The module's periodic status while frames arrive."""
        if self._last_input is None or now - self._last_input >= self.failsafe_timeout:
            return
        if self._last_status is not None and now - self._last_status < STATUS_PERIOD:
            return
        self._last_status = now
        flags = StatusFlags.INPUT_SIGNAL | StatusFlags.SERIAL_MODE | StatusFlags.PROTOCOL_VALID
        if self._binding_since is not None:
            flags |= StatusFlags.BINDING
        self._send(TelemetryType.STATUS, status_payload(flags))

    def feed(self, data: bytes, now: float) -> list[MultiFrame]:
        """Bytes that arrived at `now`; returns the frames followed."""
        self.poll(now)
        followed = []
        for frame in self.decoder.feed(data):
            self._last_input = now
            if frame.bind:
                self._bind(frame, now)
            else:
                self._binding_since = None
            if not self._follows(frame):
                self.counters.ignored += 1
                continue
            self.counters.frames += 1
            self.last_frame, self.last_frame_time = frame, now
            self.failsafe_since = None
            self.servos.command(self.calibration.channels_to_angles(frame.channels), now)
            followed.append(frame)
            if self._on_frame is not None:
                self._on_frame(frame, now)
        self._status(now)
        return followed

    def poll(self, now: float) -> bool:
        """Go to failsafe if frames have stopped by `now`; returns whether in failsafe."""
        if (
            self.last_frame_time is not None
            and not self.in_failsafe
            and now - self.last_frame_time >= self.failsafe_timeout
        ):
            self.failsafe_since = now
            self.counters.failsafes += 1
            if self.failsafe is FailsafeMode.NEUTRAL:
                self.servos.command([0.0] * len(self.servos.names), now)
        return self.in_failsafe


class SimTransmitter:
    """A thread serving a `SimReceiver` over a pty (default) or TCP on 127.0.0.1.

    `start()` returns the port for the driver: the pty's slave path, or
    socket://127.0.0.1:PORT (tcp_port 0 picks a free port). The driver may close and reopen
    the port; a TCP client that disconnects may connect again.
    """

    def __init__(
        self,
        calibration: ChannelMap,
        *,
        tcp_port: int | None = None,
        failsafe: FailsafeMode = FailsafeMode.NEUTRAL,
        servo_params: ServoParams = HS5685MH,
        servo_errors: ServoErrors | None = None,
        sub_protocol: int = DEFAULT_DSM_SUB_PROTOCOL,
        rx_num: int | None = 0,
        clock: Callable[[], float] = time.monotonic,
        history_csv: str | Path | None = None,
        on_frame: FrameCallback | None = None,
        telemetry: bool = False,
        on_history_error: Callable[[Path, OSError], None] = raise_error,
    ) -> None:
        self.servos = ServoBank(
            calibration.names,
            servo_params,
            errors=servo_errors,
            clock=clock,
            history_csv=history_csv,
            on_history_error=on_history_error,
        )
        self.receiver = SimReceiver(
            calibration,
            self.servos,
            failsafe=failsafe,
            sub_protocol=sub_protocol,
            rx_num=rx_num,
            on_frame=on_frame,
            telemetry=self._reply if telemetry else None,
        )
        self.port: str | None = None
        self._master: int | None = None
        self._tcp_port = tcp_port
        self._clock = clock
        self._selector = selectors.DefaultSelector()
        self._closers: list[Callable[[], None]] = []
        self._client: socket.socket | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def start(self) -> str:
        """Open the endpoint, start serving, and return the port the driver should open."""
        if self._thread is not None:
            raise RuntimeError('already started')
        self.port = self._open_pty() if self._tcp_port is None else self._open_tcp()
        self._thread = threading.Thread(target=self._run, name='sim-transmitter', daemon=True)
        self._thread.start()
        return self.port

    def _open_pty(self) -> str:
        master, slave = os.openpty()
        # Raw mode before the driver opens it: no echo, no newline translation of frame bytes.
        # Holding the slave open keeps the master readable while the driver reconnects.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master = master
        self._closers += [lambda: os.close(master), lambda: os.close(slave)]
        self._selector.register(master, selectors.EVENT_READ, lambda: self._read_fd(master))
        return os.ttyname(slave)

    def _open_tcp(self) -> str:
        listener = socket.create_server((LOOPBACK, self._tcp_port))
        listener.setblocking(False)
        self._closers.append(listener.close)
        self._selector.register(listener, selectors.EVENT_READ, lambda: self._accept(listener))
        return f'socket://{LOOPBACK}:{listener.getsockname()[1]}'

    def _reply(self, data: bytes) -> None:
        """Telemetry back to the driver (the transport thread calls this); a reader that is
        not listening loses it, as on a serial line."""
        try:
            if self._client is not None:
                self._client.send(data)
            elif self._master is not None:
                os.write(self._master, data)
        except OSError:
            pass

    def _read_fd(self, fd: int) -> None:
        try:
            data = os.read(fd, _READ_SIZE)
        except BlockingIOError:
            return
        self.receiver.feed(data, self._clock())

    def _accept(self, listener: socket.socket) -> None:
        try:
            client, _ = listener.accept()
        except BlockingIOError:
            return
        self._drop_client()  # one writer at a time, like a serial line
        client.setblocking(False)
        self._client = client
        self._selector.register(client, selectors.EVENT_READ, lambda: self._read_client(client))

    def _read_client(self, client: socket.socket) -> None:
        try:
            data = client.recv(_READ_SIZE)
        except BlockingIOError:
            return
        except ConnectionError:
            data = b''
        if data:
            self.receiver.feed(data, self._clock())
        else:
            self._drop_client()

    def _drop_client(self) -> None:
        if self._client is not None:
            self._selector.unregister(self._client)
            self._client.close()
            self._client = None

    def _run(self) -> None:
        # The module it stands in for reads every frame as it comes, whatever the PC does
        # beside: its reader gets the priority the system grants (light work, no physics).
        raise_thread_priority()
        try:
            while not self._stop.is_set():
                for key, _ in self._selector.select(timeout=POLL_INTERVAL):
                    key.data()
                self.receiver.poll(self._clock())
        except BaseException as exc:  # handed to stop(), which re-raises it in the owner
            self._error = exc

    def stop(self) -> None:
        """Stop serving, close the endpoint and the history log; re-raise a thread error."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._drop_client()
        for close in reversed(self._closers):
            close()
        self._closers.clear()
        self._selector.close()
        self.servos.close()
        if self._error is not None:
            raise RuntimeError('simulated transmitter thread failed') from self._error

    def __enter__(self) -> SimTransmitter:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()
