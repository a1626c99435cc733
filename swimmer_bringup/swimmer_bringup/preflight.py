"""preflight: check the rig before a run, each check ok or one line saying what to do.

    python -m swimmer_bringup.preflight SESSION [--set key.sub=value ...] [--output YAML]
                                        [--serial URL --natnet-port PORT]

In order, each needing the ones before: the serial port opens and frames go out; Motive
answers at the expected NatNet version and rate; every rigid body of the mocap file is
defined, streamed, tracked, with a small mean marker error; the links lie flat in the
water plane (the up axis and the pool frame agree with the mocap file); the swimmer's
outline is inside the pool with a margin; each joint, moved alone by a small slow step,
moves its own joint angle the right way by about the step and no other joint. The robot
ends at neutral whatever happens. Exit status 0 when every check passed, 1 when one
failed (or the simulated lab could not start), 2 for a configuration error (the session or
its files, one line per problem). A simulated session runs against its simulated lab,
started here, unless --serial and --natnet-port name one already running. The session
runner runs this first, as a process against its own hardware, with
`session.preflight.run_first` (or --preflight), reads the --output file
(swimmer_bringup.session.preflight_results) and stores it in the recording's metadata. No ROS.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from swimmer_bringup.bringup.checks import (
    JointStep,
    check_bodies,
    check_joints,
    check_natnet,
    check_outline,
    check_plane,
    check_serial,
    skipped,
)
from swimmer_bringup.bringup.lab import Lab, open_lab, ramp, session_parser
from swimmer_bringup.bringup.rig_io import FrameStreamer, MocapMonitor, joint_angles, link_poses
from swimmer_bringup.session.description import EXIT_CONFIG
from swimmer_bringup.session.endpoints import RigEndpoints, sim_rig_endpoints
from swimmer_bringup.session.preflight_results import CheckResult, write_results
from swimmer_bringup.session.preflight_settings import PreflightSettings
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_model.config.schema import ConfigError

SERIAL_PROBE = 0.5  # [s] of neutral frames for the serial check
NATNET_TIMEOUT = 3.0  # [s] for Motive to answer
MOCAP_SAMPLE = 1.0  # [s] of frames for the rate, rigid body and plane checks
MEASURE = 0.25  # [s] averaged at the end of each hold
NEUTRAL_HOLD = 0.3  # [s] of neutral frames before the port is closed

Log = Callable[[str], None]


def _print(line: str) -> None:
    print(line, flush=True)


def _mean_angles(monitor: MocapMonitor, seconds: float) -> np.ndarray | None:
    time.sleep(seconds)
    _, angles = joint_angles(monitor.since(time.monotonic() - seconds))
    return angles.mean(axis=0) if len(angles) else None


def _joint_steps(
    lab: Lab, streamer: FrameStreamer, monitor: MocapMonitor, settings: PreflightSettings
) -> list[JointStep] | None:
    """Each joint alone: +step slowly, hold, back; every joint's change."""
    n = len(lab.calibration.joints)
    neutral = np.zeros(n)
    steps = []
    for joint in range(n):
        target = neutral.copy()
        target[joint] = settings.joint_step
        time.sleep(max(0.0, settings.hold - MEASURE))
        before = _mean_angles(monitor, MEASURE)
        ramp(streamer, lab.calibration, neutral, target, settings.joint_rate)
        time.sleep(max(0.0, settings.hold - MEASURE))
        after = _mean_angles(monitor, MEASURE)
        ramp(streamer, lab.calibration, target, neutral, settings.joint_rate)
        if before is None or after is None:
            return None
        steps.append(JointStep(joint, settings.joint_step, after - before))
    return steps


def run_preflight(lab: Lab, settings: PreflightSettings, log: Log = _print) -> list[CheckResult]:
    """Every check against the lab, each logged as it completes; the robot ends at neutral."""
    results: list[CheckResult] = []

    def report(result: CheckResult) -> bool:
        results.append(result)
        log(str(result))
        return bool(result.ok)

    session, endpoints = lab.session, lab.endpoints
    names = list(lab.calibration.names)
    link = SerialLink(endpoints.serial_port, report=lambda _: None)
    streamer = FrameStreamer(link, lab.frame_template(), lab.calibration.channel_limits())
    monitor = MocapMonitor(endpoints.natnet, lab.mapping, lab.robot.swimmer.n_links)
    later = ('natnet', 'rigid bodies', 'up axis', 'outline', 'joints')
    try:
        opened = link.open()
        if opened:
            streamer.start()
            time.sleep(SERIAL_PROBE)
        sent = len(streamer.sent)
        tried = sent + link.counters.frames_dropped
        if not report(check_serial(link.url, opened, link.last_error, sent, max(tried, 1))):
            for name in later:
                report(skipped(name, 'the serial port failed'))
            return results
        where = f'{endpoints.natnet.server_address}:{endpoints.natnet.command_port}'
        try:
            info = monitor.connect(NATNET_TIMEOUT)
            version, error = str(info.natnet_version), None
            monitor.start()
            records = monitor.wait_frames(int(settings.mocap_rate * MOCAP_SAMPLE), 2 * MOCAP_SAMPLE)
        except (TimeoutError, OSError) as exc:
            version, error, records = None, str(exc), []
        frames = [(r.frame_number, r.motive_time) for r in records]
        natnet = check_natnet(where, version, error, frames, settings)
        if not report(natnet) and version is None:
            for name in later[1:]:
                report(skipped(name, 'Motive did not answer'))
            return results
        mocap_file = session.mocap.name
        if not report(check_bodies(lab.mapping, mocap_file, monitor.defined, records, settings)):
            for name in later[2:]:
                report(skipped(name, 'a rigid body is missing'))
            return results
        if not report(check_plane(records, lab.mapping.up_axis, mocap_file, settings)):
            for name in later[3:]:
                report(skipped(name, 'the mocap frame is wrong'))
            return results
        poses = next((p for r in reversed(records) if (p := link_poses(r)) is not None), None)
        if not report(check_outline(lab.robot.swimmer, poses, lab.mapping.pool, settings)):
            report(skipped('joints', 'not moved so near a wall'))
            return results
        steps = _joint_steps(lab, streamer, monitor, settings)
        if steps is None:
            report(CheckResult('joints', False, 'lost the mocap while moving the joints'))
        else:
            report(check_joints(names, steps, session.servos.name, settings))
        return results
    finally:
        if streamer.running:
            streamer.hold(lab.calibration.neutral_channels())
            time.sleep(NEUTRAL_HOLD)
        streamer.stop()
        link.close()
        monitor.stop()


def preflight(
    path: Path,
    overrides: Sequence[str] = (),
    endpoints: RigEndpoints | None = None,
    log: Log = _print,
) -> list[CheckResult]:
    """Load the session, open its lab (or use running `endpoints`), run the checks."""
    with open_lab(path, overrides, endpoints) as lab:
        return run_preflight(lab, lab.session.preflight, log)


def main(argv: Sequence[str] | None = None) -> int:
    parser = session_parser('preflight', __doc__)
    parser.add_argument('--output', type=Path, help='write the results here (YAML)')
    parser.add_argument('--serial', metavar='URL', help="a running simulated lab's serial URL")
    parser.add_argument('--natnet-port', type=int, metavar='PORT', help='and its NatNet port')
    args = parser.parse_args(argv)
    if (args.serial is None) != (args.natnet_port is None):
        parser.error('--serial and --natnet-port go together')
    running = None if args.serial is None else sim_rig_endpoints(args.serial, args.natnet_port)
    try:
        results = preflight(args.session, args.set, running)
    except ConfigError as error:
        print(error, file=sys.stderr)
        return EXIT_CONFIG
    except OSError as error:  # the simulated lab could not start
        print(f'preflight: {error}', file=sys.stderr)
        return 1
    if args.output is not None:
        write_results(args.output, results)
    passed = all(r.ok for r in results)
    print(f'preflight: {"passed" if passed else "FAILED"}', flush=True)
    return 0 if passed else 1


if __name__ == '__main__':
    sys.exit(main())
