"""The bring-up tools' own line to the rig: MULTI frames out, Motive's frames in. No ROS.

Bind, preflight and calibrate run before any node (the servo driver must not hold the port),
so they drive the module and read Motive themselves:

- `FrameStreamer` sends frames from a channel profile (a function of the time since it was
  set) through the servo driver's `FramePump` (same deadlines, same bind frames), and logs
  each frame that went out with its send time;
- `MocapMonitor` receives NatNet frames through the mocap bridge's input (`NatNetInput`: its
  frame checks, its stamps from Motive's frame times, its conversion to link poses) and
  keeps, per frame, each link's rigid body in the pool frame (position, yaw, tilt from the
  vertical, tracking, mean marker error), stamped on the same monotonic clock.

Where both are for a session (its real hardware or a simulated lab) is
`swimmer_bringup.session.endpoints`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from swimmer_driver.mocap.mapping import MocapMapping
from swimmer_driver.mocap.natnet_input import FrameConverter, NatNetInput
from swimmer_driver.mocap.planar import to_pool_frame
from swimmer_driver.mocap.tracker import MocapSample
from swimmer_driver.natnet.client import ClientConfig, NatNetClient
from swimmer_driver.natnet.frame import Frame
from swimmer_driver.natnet.messages import ServerInfo
from swimmer_driver.servo.bind_sequence import BindPlan, BindRequests, BindSequence
from swimmer_driver.servo.frame_pump import FramePump
from swimmer_driver.servo.multi import FRAME_PERIOD, MultiFrame
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_model.physics.se2 import wrap
from swimmer_model.units import NS_PER_S

Profile = Callable[[float], Sequence[int]]
"""Seconds since the profile was set -> the 16 channel values to send."""


class ProfileFrames:
    """A `FrameSource` of the template's header with the channels of a profile, a function
    of the time since it was set (held at the template's channels until one is)."""

    def __init__(self, template: MultiFrame, clock: Callable[[], float]) -> None:
        self.template = template
        self._clock = clock
        self._lock = threading.Lock()
        self._profile: Profile = lambda _: template.channels
        self._since = clock()

    def set(self, profile: Profile) -> float:
        """Send `profile` from now on; returns its start time [s on the clock]."""
        with self._lock:
            self._profile, self._since = profile, self._clock()
            return self._since

    def frame_at(self, now: float) -> tuple[MultiFrame, None]:
        with self._lock:
            return self.template.with_channels(tuple(self._profile(now - self._since))), None

    def written(self, ok: bool, now: float) -> None:
        """Nothing to learn: a profile does not depend on what went out."""


class FrameStreamer:
    """MULTI frames every `period` from a profile through a `FramePump` on its thread
    (binds as the servo driver binds); start() / stop(). `sent` logs each frame that went
    out: (send time [s, monotonic], channels)."""

    def __init__(
        self,
        link: SerialLink,
        template: MultiFrame,
        limits: Sequence[tuple[int, int]] | None = None,
        period: float = FRAME_PERIOD,
        bind_plan: BindPlan | None = None,
    ) -> None:
        self.link = link
        self.template = template
        self.sent: list[tuple[float, tuple[int, ...]]] = []
        self.profile = ProfileFrames(template, time.monotonic)
        self.pump = FramePump(
            link,
            self.profile,
            limits=limits,
            period=period,
            binds=BindRequests(bind_plan or BindPlan()),
            on_written=lambda w: self.sent.append((w.time, w.frame.channels)),
        )
        link.on_input = self.pump.binds.receive

    @property
    def refused(self) -> int:
        """Frames outside the limits, never sent."""
        return self.pump.refused

    def start(self) -> None:
        self.pump.start()

    @property
    def running(self) -> bool:
        return self.pump.running

    def set_profile(self, profile: Profile) -> float:
        """Send `profile` from now on; returns its start time [s, monotonic]."""
        return self.profile.set(profile)

    def hold(self, channels: Sequence[int]) -> float:
        return self.set_profile(lambda _: tuple(channels))

    def play(self, profile: Profile, duration: float) -> float:
        """Send `profile` for `duration` seconds (blocking), then hold its last value."""
        start = self.set_profile(profile)
        time.sleep(max(0.0, start + duration - time.monotonic()))
        last = tuple(profile(duration))
        self.hold(last)
        return start

    def bind(self, template: MultiFrame) -> BindSequence | None:
        """Bind frames with `template`'s header for the plan's window, then its normal frames
        for the listen time (blocking; the streamer must run); the finished bind or None."""
        return self.pump.bind(template)

    def stop(self) -> None:
        self.pump.stop()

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
    """One frame: its stamp [s, monotonic; Motive's frame time on this clock, never later
    than the receipt], frame number, Motive's time, each link's body (None: not streamed)."""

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


class _KeepingConverter(FrameConverter):
    """The mocap bridge's conversion, keeping the frame it converted last: the preflight
    also looks at the rigid bodies in 3-D (height, tilt) and at the untracked ones."""

    frame: Frame | None = None

    def convert(self, frame: Frame, clock_frequency_hz: int = 0) -> MocapSample | None:
        self.frame = frame
        return super().convert(frame, clock_frequency_hz)


class MocapMonitor:
    """NatNet frames as per-link records through the mocap bridge's input (its frame checks,
    stamps and conversion), on its thread; connect(), start(), stop()."""

    def __init__(self, config: ClientConfig, mapping: MocapMapping, n_links: int) -> None:
        self.mapping = mapping
        self.n_links = n_links
        self.records: list[MocapRecord] = []
        self._converter = _KeepingConverter(mapping, n_links)
        self.input = NatNetInput(config, self._converter, self._take, time.monotonic_ns)

    @property
    def client(self) -> NatNetClient:
        return self.input.client

    def connect(self, timeout: float) -> ServerInfo:
        """Handshake with Motive; TimeoutError when it does not answer, OSError for sockets."""
        return self.client.connect(timeout)

    @property
    def defined(self) -> dict[str, int]:
        """Rigid body names -> ids that Motive defines."""
        definitions = self.client.model_definitions
        return definitions.rigid_body_ids() if definitions is not None else {}

    def start(self) -> None:
        self.input.start()

    def stop(self) -> None:
        self.input.stop()

    def _take(self, sample: MocapSample, stamp_ns: int) -> None:
        """One checked, converted frame (on the input's thread): a record at its stamp."""
        links: list[BodySample | None] = [None] * self.n_links
        link_of_id = self._converter.link_of_id  # the conversion's own resolution
        up = self.mapping.up_axis
        for body in self._converter.frame.rigid_bodies:
            link = link_of_id.get(body.id)
            if link is None:
                continue
            pose = sample.links[link]
            links[link] = BodySample(
                tuple(map(float, to_pool_frame(body.position, up))),
                pose.yaw if pose is not None else math.nan,
                _tilt(body.orientation, up),
                pose is not None,
                float(sample.mean_errors[link]),
            )
        record = MocapRecord(stamp_ns / NS_PER_S, sample.frame_number, sample.time, tuple(links))
        self.records.append(record)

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
