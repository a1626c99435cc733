"""bind: bind the DSM receiver to the MULTI module and say whether it answered.

    python -m swimmer_bringup.bind SESSION [--rx-num N] [--window S] [--set key.sub=value ...]

Put the receiver in bind mode first (bind plug in, then power it up). Sends frames with the
bind bit for the bind window, then normal frames, all at neutral (the receiver keeps them
as its failsafe), with the session's servo-driver settings (sub-protocol, RX number unless
--rx-num). The receiver answered when the module reports its bind response as telemetry;
a module without telemetry leaves the question open, so a small slow test motion of the
first joint is sent and the mocap must see it. The servo driver must not be running (it
holds the port); with a session running, call its driver's bind service instead
(/<namespace>/bind, when the session allows outside commands). Exit 0:
bound; 1: not bound or not confirmed, or the rig failed; 2: a configuration error (the
session or its files, one line per problem). No ROS.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np

from swimmer_bringup.bringup.lab import Lab, open_lab, ramp, session_parser
from swimmer_bringup.bringup.rig_io import FrameStreamer, MocapMonitor, joint_angles
from swimmer_bringup.session.description import EXIT_CONFIG
from swimmer_driver.servo.bind_sequence import BindOutcome, BindPlan
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_model.config.schema import ConfigError

TEST_STEP = 0.15  # [rad] of the first joint for the test motion
TEST_RATE = 0.5  # [rad/s]
TEST_HOLD = 0.6  # [s]
MEASURE = 0.25  # [s]
NATNET_TIMEOUT = 3.0  # [s]
Log = Callable[[str], None]


def _print(line: str) -> None:
    print(line, flush=True)


def test_motion(lab: Lab, streamer: FrameStreamer, log: Log) -> bool:
    """Move the first joint by TEST_STEP and back; whether the mocap saw it follow."""
    monitor = MocapMonitor(lab.endpoints.natnet, lab.mapping, lab.robot.swimmer.n_links)
    n = len(lab.calibration.joints)
    neutral, target = np.zeros(n), np.zeros(n)
    target[0] = TEST_STEP
    name = lab.calibration.names[0]
    try:
        monitor.connect(NATNET_TIMEOUT)
        monitor.start()
        time.sleep(TEST_HOLD)
        _, before = joint_angles(monitor.since(time.monotonic() - MEASURE))
        ramp(streamer, lab.calibration, neutral, target, TEST_RATE)
        time.sleep(TEST_HOLD)
        _, after = joint_angles(monitor.since(time.monotonic() - MEASURE))
    except (TimeoutError, OSError) as error:
        log(f'bind: cannot confirm with the mocap: {error}')
        return False
    finally:
        ramp(streamer, lab.calibration, target, neutral, TEST_RATE)
        monitor.stop()
    if not len(before) or not len(after):
        log('bind: cannot confirm: the mocap does not track every link')
        return False
    moved = float(after[:, 0].mean() - before[:, 0].mean())
    followed = abs(moved) > 0.5 * TEST_STEP
    verdict = 'bound' if followed else 'not bound'
    log(f'bind: {verdict}: {name} moved {moved:+.3f} rad for a {TEST_STEP:+.3f} rad test motion')
    return followed


def bind(lab: Lab, plan: BindPlan, rx_num: int | None = None, log: Log = _print) -> bool:
    """Run the bind against the lab; whether the receiver is bound. Ends at neutral."""
    template = lab.frame_template()
    if rx_num is not None:
        template = dataclasses.replace(template, rx_num=rx_num)
    link = SerialLink(lab.endpoints.serial_port, report=lambda _: None)
    if not link.open():
        log(f'bind: cannot open {link.url}: {link.last_error}')
        return False
    streamer = FrameStreamer(link, template, bind_plan=plan)
    try:
        log(
            f'bind: sending bind frames for {plan.window:g} s (RX number {template.rx_num}); '
            'the receiver must be in bind mode'
        )
        streamer.start()
        sequence = streamer.bind(template)
        if sequence is None:
            log('bind: bind did not finish')
            return False
        log(f'bind: {sequence.message}')
        if sequence.outcome is BindOutcome.NO_TELEMETRY:
            return test_motion(lab, streamer, log)
        return sequence.outcome is BindOutcome.ANSWERED
    finally:
        streamer.hold(lab.calibration.neutral_channels())
        time.sleep(0.2)
        streamer.stop()
        link.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = session_parser('bind', __doc__)
    parser.add_argument('--rx-num', type=int, help='RX number to bind (default: the session)')
    parser.add_argument('--window', type=float, default=BindPlan.window, help='bind seconds')
    args = parser.parse_args(argv)
    try:
        plan = BindPlan(window=args.window)
    except ValueError as error:
        parser.error(str(error))
    try:
        with open_lab(args.session, args.set) as lab:
            return 0 if bind(lab, plan, args.rx_num) else 1
    except ConfigError as error:
        print(error, file=sys.stderr)
        return EXIT_CONFIG
    except OSError as error:
        print(f'bind: {error}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
