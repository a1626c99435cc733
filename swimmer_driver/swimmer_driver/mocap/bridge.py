"""The mocap bridge's core: each input sample tracked into the values the bridge publishes,
and its health report over each diagnostics period.

A sample is tracked (tracker.SwimmerTracker, checked against the robot's joint limits,
joint offsets and joint rates) and handed to the node's publish callback; a sample whose
tracking or publishing raises is counted and described, never raised, so one frame cannot
stop the input that delivered it. The age of a state at publish is the node
clock (given, integer nanoseconds) minus the sample's stamp. Pure Python: the node turns
these values into messages.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from swimmer_driver.mocap.diagnostics import BridgeHealth, HealthReport, InputCounters
from swimmer_driver.mocap.planar import yaw_quaternion
from swimmer_driver.mocap.tracker import MocapSample, SwimmerTracker, TrackedState
from swimmer_driver.natnet.client import ClientConfig
from swimmer_model.config.robot import RobotConfig
from swimmer_model.units import NS_PER_S

Publish = Callable[[TrackedState], None]


@dataclass(frozen=True)
class LinkReading:
    """One link of a state as SwimmerState carries it (LinkPose)."""

    x: float
    y: float
    yaw: float
    valid: bool
    tracked: bool
    mean_error: float


@dataclass(frozen=True)
class JointReading:
    """The joints a state measured (angle and rate defined), as JointState carries them."""

    names: list[str]
    positions: list[float]
    velocities: list[float]


@dataclass(frozen=True)
class LinkPoseOut:
    """A valid link's smoothed planar pose as a 3-D pose: position and (qx, qy, qz, qw)."""

    link: int
    x: float
    y: float
    quaternion: tuple[float, float, float, float]


def link_readings(state: TrackedState, poses: np.ndarray) -> list[LinkReading]:
    """Each link's (x, y, yaw) of `poses` (the state's smoothed or raw links) and flags."""
    return [
        LinkReading(x, y, yaw, valid, tracked, error)
        for (x, y, yaw), valid, tracked, error in zip(
            poses.tolist(),
            state.link_valid.tolist(),
            state.link_tracked.tolist(),
            state.mean_errors.tolist(),
            strict=True,
        )
    ]


def joint_reading(state: TrackedState, joint_names: tuple[str, ...]) -> JointReading | None:
    """The tracked joints (angle and rate finite); None if the state measured none."""
    tracked = np.flatnonzero(np.isfinite(state.joint_angles) & np.isfinite(state.joint_rates))
    if not tracked.size:
        return None
    return JointReading(
        [joint_names[j] for j in tracked],
        state.joint_angles[tracked].tolist(),
        state.joint_rates[tracked].tolist(),
    )


def link_poses_out(state: TrackedState) -> list[LinkPoseOut]:
    """The valid links' smoothed poses, each for its own link topic."""
    return [
        LinkPoseOut(k, x, y, yaw_quaternion(yaw))
        for k, ((x, y, yaw), valid) in enumerate(
            zip(state.links.tolist(), state.link_valid.tolist(), strict=True)
        )
        if valid
    ]


def natnet_config(values: Mapping[str, Any]) -> ClientConfig:
    """The NatNet client's configuration from the bridge's parameters."""
    return ClientConfig(
        server_address=values['server_address'],
        command_port=values['command_port'],
        data_port=values['data_port'],
        multicast=bool(values['multicast_address']),
        multicast_group=values['multicast_address'] or ClientConfig.multicast_group,
        local_address=values['local_address'],
    )


class BridgeCore:
    """Tracks samples, counts what was published or not handled, reports the health."""

    def __init__(
        self,
        robot: RobotConfig,
        smoothing_window: int,
        max_yaw_rate: float,
        clock_ns: Callable[[], int],
        health_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """clock_ns: the clock of the samples' stamps [ns]; health_clock: the diagnostics
        interval's [s]."""
        swimmer = robot.swimmer
        self.tracker = SwimmerTracker(
            swimmer.n_links,
            swimmer.base_link,
            smoothing_window,
            max_yaw_rate,
            (robot.lower, robot.upper),
            swimmer.l,
            robot.max_rate,
        )
        self.health = BridgeHealth(robot.link_names, health_clock)
        self._clock_ns = clock_ns
        self.published = 0
        self.unhandled = 0  # samples whose tracking or publishing raised

    def handle(self, sample: MocapSample, stamp_ns: int, publish: Publish) -> str | None:
        """Track one sample and publish its state; what went wrong, or None."""
        try:
            state = self.tracker.update(sample)
            publish(state)
            self.published += 1
            self.health.record(state, (self._clock_ns() - stamp_ns) / NS_PER_S)
        except Exception as error:  # one sample must not stop the input that delivered it
            self.unhandled += 1
            return f'frame {sample.frame_number} not handled: {type(error).__name__}: {error}'
        return None

    def report(self, input_status: dict[str, str], counters: InputCounters) -> HealthReport:
        """The diagnostics period's report, with the input's status and counters."""
        status = {**input_status, 'unhandled samples': str(self.unhandled)}
        return self.health.report(self.tracker.stats, status, counters)
