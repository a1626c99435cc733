"""The swimmer from per-link planar poses, frame by frame: joint angles, body pose, rates.

Chain convention (swimmer_model/doc/model.md): joint j joins links j and j+1,
theta_j = beta_{j+1} - beta_j.
A joint angle is always published as a principal value in [-pi, pi): the relative yaw of its
two links, smoothed on a series re-anchored to the principal value at every tracking loss,
so no history can leave it on another 2*pi branch.
Each link's yaw is continuous over time (the branch nearest its last accepted value), so the
body heading beta counts whole turns.

A link whose yaw moves further between frames than `max_yaw_rate` allows (plus
YAW_TOLERANCE for noise) is flagged untracked for that frame and not integrated: Motive flips
a symmetric marker set by 180 degrees now and then. The yaw is compared with the last two
accepted values, so one implausible but accepted outlier cannot make the next good frame
look like a jump; after a gap of pi / max_yaw_rate any yaw is plausible again. A link whose
centre moved further than MAX_LINK_SPEED allows (plus SHIFT_TOLERANCE) since both its last
two accepted positions is refused the same way (a corrupt position). So every link
is also checked against the chain (chain_check.ChainCheck): the joint position both
neighbours' poses imply (given the joint offsets) and the joint limits, whichever neighbour
is measured, or with none its own last accepted yaw; a flip, however long, passes neither.

Link poses and joint angles are smoothed with a causal moving average
(smoothing.FrameWindow); the body pose is the base link's, its velocity is expressed in the
body frame. Values that a frame did not measure are NaN and flagged invalid, never held.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from swimmer_driver.mocap.chain_check import ChainCheck, JointHistory, LinkCandidate
from swimmer_driver.mocap.planar import PlanarPose, unwrap
from swimmer_driver.mocap.smoothing import FrameWindow
from swimmer_model.physics.se2 import wrap

log = logging.getLogger(__name__)

LINK_CHANNELS = 3  # x, y, yaw
DEFAULT_MAX_YAW_RATE = 20.0  # [rad/s] no link of a servo-driven swimmer turns faster
YAW_TOLERANCE = 0.2  # [rad] allowed beyond max_yaw_rate between two frames (noise, fit)
MAX_LINK_SPEED = 2.0  # [m/s] no link centre of a servo-driven swimmer moves faster
SHIFT_TOLERANCE = 0.02  # [m] allowed beyond MAX_LINK_SPEED between two frames (noise, fit)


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
    mean_errors: tuple[float, ...] = ()  # per link, the tracker's mean marker error [m]; NaN
    #                                      where untracked; () when the input reports none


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
    link_valid: np.ndarray  # tracked and accepted (not an implausible yaw jump)
    link_tracked: np.ndarray  # reported tracked by the input
    mean_errors: np.ndarray  # per link [m], NaN where not reported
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
    yaw_jumps: list[int] = field(default_factory=list)  # frames each link's yaw jumped (or
    #                                                   did not fit the chain)


class SwimmerTracker:
    """Turns MocapSamples into TrackedStates for an N-link chain with a given base link."""

    def __init__(
        self,
        n_links: int,
        base_link: int,
        window: int,
        max_yaw_rate: float = DEFAULT_MAX_YAW_RATE,
        joint_limits: tuple[np.ndarray, np.ndarray] | None = None,
        joint_offsets: np.ndarray | None = None,
        joint_max_rates: np.ndarray | None = None,
    ) -> None:
        """joint_limits: (lower, upper) per joint [rad], None checks no joint's angle;
        joint_offsets: per link its centre-to-joint offset l [m], None checks no joint's
        position; joint_max_rates: per joint [rad/s], None checks no joint's rate."""
        if not 0 <= base_link < n_links:
            raise ValueError(f'base link {base_link} outside [0, {n_links - 1}]')
        if not max_yaw_rate > 0.0:
            raise ValueError(f'max_yaw_rate must be positive, got {max_yaw_rate}')
        self.n_links = n_links
        self.base_link = base_link
        self.max_yaw_rate = max_yaw_rate
        if joint_limits is None:
            joint_limits = (np.full(n_links - 1, -math.inf), np.full(n_links - 1, math.inf))
        self.lower, self.upper = (np.asarray(v, dtype=float) for v in joint_limits)
        if self.lower.shape != (n_links - 1,) or self.upper.shape != (n_links - 1,):
            raise ValueError(f'joint limits for {self.lower.size} joints, not {n_links - 1}')
        self._chain = ChainCheck(self.lower, self.upper, joint_offsets, joint_max_rates)
        self.stats = TrackerStats(untracked=[0] * n_links, yaw_jumps=[0] * n_links)
        self._window = FrameWindow(LINK_CHANNELS * n_links + n_links - 1, window)
        # Per link, its last two accepted (continuous yaw [rad], time [s]), newest last.
        self._yaws: list[list[tuple[float, float]]] = [[] for _ in range(n_links)]
        # Per link, its last two accepted positions (x, y [m], time [s]), newest last.
        self._positions: list[list[tuple[float, float, float]]] = [[] for _ in range(n_links)]
        self._theta: list[float | None] = [None] * (n_links - 1)  # continuous joint angles
        self._joints: JointHistory = {}  # per joint its last measured angle and time
        self._last: tuple[int, float] | None = None

    def update(self, sample: MocapSample) -> TrackedState:
        """Take the next frame; return the state it measures. ValueError for a sample that
        cannot be one (wrong link count, a time that is not a finite number)."""
        n = self.n_links
        if len(sample.links) != n:
            raise ValueError(f'{len(sample.links)} link poses for {n} links')
        if not math.isfinite(sample.time):
            raise ValueError(f'sample time {sample.time} is not a finite number')
        self._check_order(sample)
        raw = np.full((n, LINK_CHANNELS), np.nan)
        reported = np.array([_usable(pose) for pose in sample.links])
        tracked = reported.copy()
        candidates: dict[int, LinkCandidate] = {}
        histories: dict[int, list[tuple[float, float]]] = {}
        for k, pose in enumerate(sample.links):
            if not reported[k]:
                self.stats.untracked[k] += 1
                continue
            plausible = self._plausible_yaw(k, pose.yaw, sample.time)
            if plausible is not None and self._plausible_position(k, pose, sample.time):
                yaw, moved, histories[k] = plausible
                candidates[k] = LinkCandidate(pose.x, pose.y, yaw, moved)
        refused = self._chain.refused(candidates, self._joints, sample.time)
        for k in range(n):
            if not reported[k]:
                continue
            if k not in candidates or k in refused:
                self.stats.yaw_jumps[k] += 1
                tracked[k] = False
                continue
            candidate, self._yaws[k] = candidates[k], histories[k]
            self._positions[k] = [*self._positions[k][-1:], (candidate.x, candidate.y, sample.time)]
            raw[k] = candidate.x, candidate.y, candidate.yaw
        theta = np.full(n - 1, np.nan)
        for j, angle in enumerate(wrap(raw[1:, 2] - raw[:-1, 2]).tolist()):
            # Smoothed on a series continuous since the joint was last re-anchored (at each
            # tracking loss) to the principal value, so averages across +-pi mean something.
            if not math.isfinite(angle):
                self._theta[j] = None
                continue
            self._joints[j] = angle, sample.time
            previous = self._theta[j]
            self._theta[j] = angle if previous is None else unwrap(previous, angle)
            theta[j] = self._theta[j]
        self._window.push(sample.frame_number, sample.time, np.concatenate([raw.ravel(), theta]))
        self.stats.frames += 1
        return self._state(sample, tracked, reported, raw)

    def _plausible_position(self, link: int, pose: PlanarPose, time: float) -> bool:
        """Whether the link is no further from one of its last two accepted positions than
        MAX_LINK_SPEED (plus SHIFT_TOLERANCE) allows (true without one): like the yaw, one
        accepted outlier cannot make the next good position look like a jump."""
        history = self._positions[link]
        return not history or any(
            math.hypot(pose.x - x, pose.y - y) <= MAX_LINK_SPEED * (time - then) + SHIFT_TOLERANCE
            for x, y, then in history
        )

    def _plausible_yaw(
        self, link: int, yaw: float, time: float
    ) -> tuple[float, float, list[tuple[float, float]]] | None:
        """For a measured `yaw`: the link's continuous yaw [rad], how far it moved from the
        accepted yaw it is judged against (inf without one) and the history to keep if it is
        accepted; None if it jumped."""
        history = self._yaws[link]
        if not history:
            return wrap(yaw), math.inf, [(wrap(yaw), time)]
        for index in range(len(history) - 1, -1, -1):
            reference, then = history[index]
            continuous = unwrap(reference, yaw)
            moved = abs(continuous - reference)
            if moved <= min(self.max_yaw_rate * (time - then) + YAW_TOLERANCE, math.pi):
                return continuous, moved, [history[index], (continuous, time)]
        return None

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
                self._yaws = [[] for _ in range(self.n_links)]
                self._positions = [[] for _ in range(self.n_links)]
                self._joints = {}
                self._theta = [None] * (self.n_links - 1)
            else:
                self.stats.dropped_frames += sample.frame_number - last_frame - 1
        self._last = (sample.frame_number, sample.time)

    def _state(
        self, sample: MocapSample, tracked: np.ndarray, reported: np.ndarray, raw: np.ndarray
    ) -> TrackedState:
        n = self.n_links
        split = LINK_CHANNELS * n
        mean, rate = self._window.mean(), self._window.rate()
        joint_tracked = tracked[:-1] & tracked[1:]
        links = np.where(tracked[:, None], mean[:split].reshape(n, LINK_CHANNELS), np.nan)
        link_rates = np.where(tracked[:, None], rate[:split].reshape(n, LINK_CHANNELS), np.nan)
        joint_angles = np.where(joint_tracked, wrap(mean[split:]), np.nan)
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
            reported,
            _mean_errors(sample, n),
            links,
            raw,
            body_pose,
            body_velocity,
            joint_angles,
            joint_rates,
        )


def _usable(pose: PlanarPose | None) -> bool:
    """A pose whose every number is finite (an input's None is no pose)."""
    return pose is not None and all(map(math.isfinite, pose))


def _mean_errors(sample: MocapSample, n_links: int) -> np.ndarray:
    if len(sample.mean_errors) != n_links:
        return np.full(n_links, np.nan)
    return np.array(sample.mean_errors, dtype=float)
