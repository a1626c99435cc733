"""The swimmer from per-link planar poses, frame by frame: joint angles, body pose, rates.

Chain convention (swimmer_model/doc/model.md): joint j joins links j and j+1,
theta_j = beta_{j+1} - beta_j.
Angles are continuous over time: each link's yaw and each joint angle takes the branch
nearest its previous value (the first one in [-pi, pi)), so nothing jumps by 2*pi. Link
poses and joint angles are smoothed with a causal moving average of the unwrapped values
(smoothing.FrameWindow); the body pose is the base link's, its velocity is expressed in the
body frame. Values that a frame did not measure are NaN and flagged invalid, never held.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from swimmer_driver.mocap.planar import PlanarPose, unwrap
from swimmer_driver.mocap.smoothing import FrameWindow
from swimmer_model.physics.se2 import wrap

log = logging.getLogger(__name__)

LINK_CHANNELS = 3  # x, y, yaw
NS_PER_S = 1_000_000_000  # stamps are integer nanoseconds of ROS time


@dataclass(frozen=True)
class MocapSample:
    """One tracker frame: per link its planar pose in the pool frame, None if untracked.

    time: the tracker's own clock [s], used for rates (free of network jitter);
    latency: what the tracker reports for this frame [s].
    """

    frame_number: int
    time: float
    links: tuple[PlanarPose | None, ...]
    latency: float = 0.0


SampleSink = Callable[[MocapSample, int], None]
"""Where an input hands over each sample, with the ROS time [ns] to stamp its state with."""


@dataclass(frozen=True)
class TrackedState:
    """The swimmer in one frame. Arrays: links (N, 3) as x [m], y [m], yaw [rad];
    body_pose (x, y, beta); body_velocity (u, w, omega) in the body frame [m/s, m/s, rad/s];
    joint_angles, joint_rates (N-1,) [rad, rad/s]. NaN wherever the frame measured nothing.
    """

    frame_number: int
    time: float
    latency: float
    valid: bool  # every link tracked and every value defined
    link_valid: np.ndarray
    links: np.ndarray  # smoothed
    links_raw: np.ndarray  # this frame's measurement, yaw on the same continuous branch
    body_pose: np.ndarray
    body_velocity: np.ndarray
    joint_angles: np.ndarray
    joint_rates: np.ndarray


@dataclass
class TrackerStats:
    """Totals since start."""

    frames: int = 0
    dropped_frames: int = 0  # frame numbers missing between consecutive frames
    restarts: int = 0  # frame number or time went backwards: history cleared
    untracked: list[int] = field(default_factory=list)  # frames each link was untracked


class SwimmerTracker:
    """Turns MocapSamples into TrackedStates for an N-link chain with a given base link."""

    def __init__(self, n_links: int, base_link: int, window: int) -> None:
        if not 0 <= base_link < n_links:
            raise ValueError(f'base link {base_link} outside [0, {n_links - 1}]')
        self.n_links = n_links
        self.base_link = base_link
        self.stats = TrackerStats(untracked=[0] * n_links)
        self._window = FrameWindow(LINK_CHANNELS * n_links + n_links - 1, window)
        self._yaw: list[float | None] = [None] * n_links
        self._theta: list[float | None] = [None] * (n_links - 1)
        self._last: tuple[int, float] | None = None

    def update(self, sample: MocapSample) -> TrackedState:
        """Take the next frame; return the state it measures."""
        if len(sample.links) != self.n_links:
            raise ValueError(f'{len(sample.links)} link poses for {self.n_links} links')
        self._check_order(sample)
        n = self.n_links
        raw = np.full((n, LINK_CHANNELS), np.nan)
        tracked = np.array([pose is not None for pose in sample.links])
        for k, pose in enumerate(sample.links):
            if pose is None:
                self.stats.untracked[k] += 1
                continue
            previous = self._yaw[k]
            yaw = wrap(pose.yaw) if previous is None else unwrap(previous, pose.yaw)
            self._yaw[k] = yaw
            raw[k] = pose.x, pose.y, yaw
        theta = np.full(n - 1, np.nan)
        for j in range(n - 1):
            if tracked[j] and tracked[j + 1]:
                angle = wrap(raw[j + 1, 2] - raw[j, 2])
                previous = self._theta[j]
                self._theta[j] = angle if previous is None else unwrap(previous, angle)
                theta[j] = self._theta[j]
        self._window.push(sample.frame_number, sample.time, np.concatenate([raw.ravel(), theta]))
        self.stats.frames += 1
        return self._state(sample, tracked, raw)

    def _check_order(self, sample: MocapSample) -> None:
        if self._last is not None:
            last_frame, last_time = self._last
            if sample.frame_number <= last_frame or sample.time <= last_time:
                log.warning(
                    'mocap stream restarted (frame %d at %.6f s after frame %d at '
                    '%.6f s): smoothing history cleared',
                    sample.frame_number,
                    sample.time,
                    last_frame,
                    last_time,
                )
                self.stats.restarts += 1
                self._window.clear()
            else:
                self.stats.dropped_frames += sample.frame_number - last_frame - 1
        self._last = (sample.frame_number, sample.time)

    def _state(self, sample: MocapSample, tracked: np.ndarray, raw: np.ndarray) -> TrackedState:
        n = self.n_links
        split = LINK_CHANNELS * n
        mean, rate = self._window.mean(), self._window.rate()
        joint_tracked = tracked[:-1] & tracked[1:]
        links = np.where(tracked[:, None], mean[:split].reshape(n, LINK_CHANNELS), np.nan)
        link_rates = np.where(tracked[:, None], rate[:split].reshape(n, LINK_CHANNELS), np.nan)
        joint_angles = np.where(joint_tracked, mean[split:], np.nan)
        joint_rates = np.where(joint_tracked, rate[split:], np.nan)
        body_pose = links[self.base_link]
        x_dot, y_dot, beta_dot = link_rates[self.base_link]
        cos, sin = math.cos(body_pose[2]), math.sin(body_pose[2])
        body_velocity = np.array([cos * x_dot + sin * y_dot, -sin * x_dot + cos * y_dot, beta_dot])
        valid = bool(
            tracked.all() and np.isfinite(link_rates).all() and np.isfinite(joint_rates).all()
        )
        return TrackedState(
            sample.frame_number,
            sample.time,
            sample.latency,
            valid,
            tracked,
            links,
            raw,
            body_pose,
            body_velocity,
            joint_angles,
            joint_rates,
        )
