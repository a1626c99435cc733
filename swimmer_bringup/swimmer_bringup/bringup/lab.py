"""The lab a bring-up tool works in: a session's real hardware, or its simulated lab started
in this process (transmitter, servos, pool and Motive on loopback). Also the moves the
tools share: slow ramps between joint poses. No ROS."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swimmer_bringup.bringup.rig_io import FrameStreamer
from swimmer_bringup.session.description import Session, load
from swimmer_bringup.session.endpoints import RigEndpoints, rig_endpoints
from swimmer_bringup.session.sim_hardware import sim_setup_of
from swimmer_driver.mocap.mapping import MocapMapping, load_mocap
from swimmer_driver.servo.calibration import Calibration
from swimmer_driver.servo.multi import MultiFrame
from swimmer_driver.servo.parameters import neutral_frame
from swimmer_driver.sim.hardware import SimHardware
from swimmer_model.config.robot import RobotConfig


@dataclass(frozen=True)
class Lab:
    """A loaded session, its configs, and where its hardware is."""

    session: Session
    robot: RobotConfig
    calibration: Calibration
    mapping: MocapMapping
    endpoints: RigEndpoints
    sim: SimHardware | None = None

    def frame_template(self) -> MultiFrame:
        """The frame the servo driver of this session would send at neutral (its node
        parameters: sub-protocol, RX number, channel count, power)."""
        return neutral_frame(self.calibration, self.session.config.nodes.servo_driver.model_dump())


def session_parser(prog: str, doc: str) -> argparse.ArgumentParser:
    """A bring-up tool's command line: the session file and --set overrides; the
    description is the docstring's first line after 'prog: '."""
    parser = argparse.ArgumentParser(prog=prog, description=doc.split('\n\n')[0].split(': ', 1)[1])
    parser.add_argument('session', type=Path, help='session description YAML')
    parser.add_argument(
        '--set', action='append', default=[], metavar='KEY=VALUE', help='override a key'
    )
    return parser


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@contextlib.contextmanager
def open_lab(
    path: str | Path, overrides: Sequence[str] = (), endpoints: RigEndpoints | None = None
) -> Iterator[Lab]:
    """The session's lab for the duration of the block. A simulated session starts its
    simulated hardware here unless `endpoints` (an already running lab) are given.
    Configuration errors raise ConfigError (one line per problem)."""
    session = load(path, list(overrides))
    robot, calibration = session.robot_config, session.calibration
    mapping = load_mocap(session.mocap, robot.swimmer.n_links)
    sim = None
    try:
        if endpoints is None and session.simulated:
            sim = SimHardware(sim_setup_of(session), log=_stderr)
            started = sim.start()
            endpoints = rig_endpoints(session, started.serial_port, started.natnet_command_port)
        elif endpoints is None:
            endpoints = rig_endpoints(session)
        yield Lab(session, robot, calibration, mapping, endpoints, sim)
    finally:
        if sim is not None:
            sim.stop()


def ramp(
    streamer: FrameStreamer,
    calibration: Calibration,
    start: Sequence[float],
    end: Sequence[float],
    rate: float,
) -> None:
    """Move the joints from `start` to `end` [rad] in a straight line at `rate` [rad/s] of
    the joint that moves most (blocking), then hold `end`."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    duration = float(np.max(np.abs(end - start))) / rate
    if duration <= 0:
        streamer.hold(calibration.angles_to_channels(end).channels)
        return

    def profile(t: float) -> tuple[int, ...]:
        s = min(max(t / duration, 0.0), 1.0)
        return calibration.angles_to_channels(start + s * (end - start)).channels

    streamer.play(profile, duration)
