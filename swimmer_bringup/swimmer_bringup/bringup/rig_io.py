"""The bring-up tools' own line to the rig: MULTI frames out, Motive's frames in. No ROS.

Bind, preflight and calibrate run before any node (the servo driver must not hold the port),
so they drive the module and read Motive themselves:

- `FrameStreamer` writes a frame every period on its own thread from a channel profile (a
  function of the time since it was set), logs each frame that went out with its send time,
  and passes the module's telemetry to a callback;
- `MocapMonitor` receives NatNet frames on its own thread and keeps, per frame, each link's
  rigid body in the pool frame (position, yaw, tilt from the vertical, tracking, mean marker
  error), stamped with the receive time on the same monotonic clock.

`rig_endpoints` says where both are for a session: its real hardware, or a simulated lab.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from swimmer_bringup.session.description import Session
from swimmer_driver.mocap.mapping import MocapMapping
from swimmer_driver.mocap.planar import planar_pose, to_pool_frame
from swimmer_driver.natnet.client import ClientConfig, NatNetClient
from swimmer_driver.natnet.messages import ServerInfo
from swimmer_driver.servo.calibration import Calibration
from swimmer_driver.servo.multi import FRAME_PERIOD, MultiFrame, encode_frame
from swimmer_driver.servo.parameters import neutral_frame
from swimmer_driver.servo.serial_link import FrameScheduler, SerialLink
from swimmer_driver.servo.telemetry import Telemetry, TelemetryDecoder
from swimmer_model.physics.se2 import wrap

Profile = Callable[[float], Sequence[int]]
"""Seconds since the profile was set -> the 16 channel values to send."""
POLL_TIMEOUT = 0.05  # [s] longest wait of the mocap thread for a frame


@dataclass(frozen=True)
class RigEndpoints:
    serial_port: str
    natnet: ClientConfig


def rig_endpoints(session: Session, sim_serial: str = '', sim_natnet_port: int = 0) -> RigEndpoints:
    """The real hardware's endpoints, or the simulated lab's (its serial URL, NatNet port)."""
    if session.simulated:
        return RigEndpoints(
            sim_serial,
            ClientConfig('127.0.0.1', sim_natnet_port, multicast=False, local_address='127.0.0.1'),
        )
    real = session.real_endpoints()
    multicast = bool(real.natnet_multicast)
    config = ClientConfig(
        real.natnet_server,
        real.natnet_command_port,
        real.natnet_data_port,
        multicast=multicast,
        **({'multicast_group': real.natnet_multicast} if multicast else {}),
        local_address=real.natnet_local,
    )
    return RigEndpoints(real.serial_port, config)


def frame_template(session: Session, calibration: Calibration) -> MultiFrame:
    """The frame the servo driver of this session would send at neutral (its node
    parameters: sub-protocol, RX number, channel count, power)."""
    return neutral_frame(calibration, session.config.nodes.servo_driver.model_dump())


class FrameStreamer:
    """MULTI frames every `period` from a profile, on a thread; start() / stop()."""

    def __init__(
        self,
        link: SerialLink,
        template: MultiFrame,
        limits: Sequence[tuple[int, int]] | None = None,
        period: float = FRAME_PERIOD,
        on_telemetry: Callable[[list[Telemetry]], None] | None = None,
    ) -> None:
        self.link = link
        self.template = template
        self.limits = limits
        self.period = period
        self.sent: list[tuple[float, tuple[int, ...]]] = []
        self.refused = 0
        self.telemetry: list[Telemetry] = []
        self._on_telemetry = on_telemetry
        self._decoder = TelemetryDecoder()
        link.on_input = self._input
        self._lock = threading.Lock()
        self._profile: Profile = lambda _: template.channels
        self._frame_of: Callable[[float], MultiFrame | None] | None = None
        self._since = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='bringup-frames', daemon=True)

    def _input(self, data: bytes) -> None:
        messages = self._decoder.feed(data)
        if messages:
            self.telemetry.extend(messages)
            if self._on_telemetry is not None:
                self._on_telemetry(messages)

    def start(self) -> None:
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def set_profile(self, profile: Profile) -> float:
        """Send `profile` from now on; returns its start time [s, monotonic]."""
        with self._lock:
            self._profile, self._frame_of = profile, None
            self._since = time.monotonic()
            return self._since

    def set_frames(self, frame_of: Callable[[float], MultiFrame | None]) -> float:
        """Send whole frames (bind bit and all) from `frame_of(now)` until it returns None,
        then the template; returns the start time."""
        with self._lock:
            self._frame_of = frame_of
            self._since = time.monotonic()
            return self._since

    def hold(self, channels: Sequence[int]) -> float:
        return self.set_profile(lambda _: tuple(channels))

    def play(self, profile: Profile, duration: float) -> float:
        """Send `profile` for `duration` seconds (blocking), then hold its last value."""
        start = self.set_profile(profile)
        time.sleep(max(0.0, start + duration - time.monotonic()))
        last = tuple(profile(duration))
        self.hold(last)
        return start

    def _next(self, now: float) -> MultiFrame:
        with self._lock:
            if self._frame_of is not None:
                frame = self._frame_of(now)
                if frame is not None:
                    return frame
                self._frame_of = None
                self._profile = lambda _: self.template.channels
            return self.template.with_channels(tuple(self._profile(now - self._since)))

    def _run(self) -> None:
        scheduler = FrameScheduler(self.period)
        while not self._stop.is_set():
            scheduler.wait()
            now = time.monotonic()
            frame = self._next(now)
            try:
                data = encode_frame(frame, self.limits)
            except ValueError:  # outside the limits: never sent
                self.refused += 1
                continue
            if self.link.write(data, now):
                self.sent.append((now, frame.channels))

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def channel_history(self, channel: int, since: float = -math.inf) -> np.ndarray:
        """(K, 2) send times [s] and values of one channel, frames sent after `since`."""
        rows = [(t, channels[channel]) for t, channels in list(self.sent) if t >= since]
        return np.array(rows, dtype=float).reshape(-1, 2)


@dataclass(frozen=True)
class BodySample:
    """One link's rigid body in one frame, in the pool frame: position [m], yaw [rad], tilt
    of its z axis from the vertical [rad], tracking, mean marker error [m]."""

    position: tuple[float, float, float]
    yaw: float
    tilt: float
    tracked: bool
    mean_error: float


@dataclass(frozen=True)
class MocapRecord:
    """One frame: receive time [s, monotonic], frame number, each link's body (None: not
    streamed)."""

    t: float
    frame_number: int
    motive_time: float
    links: tuple[BodySample | None, ...]


def _tilt(orientation: Sequence[float], up_axis: str) -> float:
    qx, qy, qz = to_pool_frame(orientation[:3], up_axis)
    qw = orientation[3]
    norm = qx * qx + qy * qy + qz * qz + qw * qw
    if not norm > 0:
        return math.nan
    zz = 1.0 - 2.0 * (qx * qx + qy * qy) / norm
    return math.acos(max(-1.0, min(1.0, zz)))


class MocapMonitor:
    """NatNet frames as per-link records, on a thread; connect(), start(), stop()."""

    def __init__(self, config: ClientConfig, mapping: MocapMapping, n_links: int) -> None:
        self.client = NatNetClient(config)
        self.mapping = mapping
        self.n_links = n_links
        self.records: list[MocapRecord] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='bringup-mocap', daemon=True)

    def connect(self, timeout: float) -> ServerInfo:
        """Handshake with Motive; TimeoutError when it does not answer, OSError for sockets."""
        return self.client.connect(timeout)

    @property
    def defined(self) -> dict[str, int]:
        """Rigid body names -> ids that Motive defines."""
        definitions = self.client.model_definitions
        return definitions.rigid_body_ids() if definitions is not None else {}

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self.client.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            frames = self.client.poll(POLL_TIMEOUT)
            now = time.monotonic()
            link_of_id = self.mapping.resolve(self.defined or None).link_of_id
            for frame in frames:
                links: list[BodySample | None] = [None] * self.n_links
                for body in frame.rigid_bodies:
                    link = link_of_id.get(body.id)
                    if link is None:
                        continue
                    pose = planar_pose(body.position, body.orientation, self.mapping.up_axis)
                    position = to_pool_frame(body.position, self.mapping.up_axis)
                    links[link] = BodySample(
                        tuple(map(float, position)),
                        pose.yaw if pose is not None else math.nan,
                        _tilt(body.orientation, self.mapping.up_axis),
                        bool(body.tracking_valid and pose is not None),
                        float(body.mean_error),
                    )
                self.records.append(
                    MocapRecord(now, frame.frame_number, frame.timestamp, tuple(links))
                )

    def since(self, t: float) -> list[MocapRecord]:
        return [r for r in list(self.records) if r.t >= t]

    def wait_frames(self, count: int, timeout: float) -> list[MocapRecord]:
        """The next `count` frames (fewer if `timeout` [s] passes first)."""
        start = time.monotonic()
        while time.monotonic() - start < timeout:
            got = self.since(start)
            if len(got) >= count:
                return got
            time.sleep(0.02)
        return self.since(start)


def joint_angles(records: Sequence[MocapRecord]) -> tuple[np.ndarray, np.ndarray]:
    """Receive times (K,) and joint angles (K, N-1) [rad] of the frames where every link is
    tracked; theta_j = beta_{j+1} - beta_j, unwrapped in time."""
    times, angles = [], []
    for record in records:
        if all(body is not None and body.tracked for body in record.links):
            yaws = np.array([body.yaw for body in record.links])
            times.append(record.t)
            angles.append(wrap(np.diff(yaws)))
    if not angles:
        return np.zeros(0), np.zeros((0, 0))
    return np.array(times), np.unwrap(np.array(angles), axis=0)


def link_poses(record: MocapRecord) -> np.ndarray | None:
    """(N, 3) planar link poses of a frame where every link is tracked, else None."""
    if not all(body is not None and body.tracked for body in record.links):
        return None
    return np.array([(b.position[0], b.position[1], b.yaw) for b in record.links])
