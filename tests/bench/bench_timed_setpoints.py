"""Benchmark of time-stamped commands: the value on the wire against the gait intended for
the instant it is on the wire.

    ros_ws/swimmer exec python tests/bench/bench_timed_setpoints.py [--seconds S] [--frequency HZ]

(with ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST set). gait_generator runs the
paper's 3-link gait (eps 0.78, phi 0.25, 50 Hz setpoints) and servo_driver its fixed 11 ms
frames, each its own process; this process holds the pty (the simulated transmitter stamps
each decoded frame's arrival, system clock) and listens to the setpoints. The intended gait
is the formula of swimmer_msgs/Gait (theta_1,2 = eps cos(s -/+ phi/2)) with the gait phase s
fitted to the setpoints' (stamp, phase): nothing the driver computed. Prints one JSON
object, angles in mrad, times in ms:

- wire_error: |angle on the wire - intended angle at its arrival| over the running gait, and
  as a percentage of eps (the channel's quantum, 1.7 mrad, sets a floor of about 0.9 mrad).
- effective_latency: the delay that best aligns the wire with the intended gait.
- held: the same figures for what the wire carried before time-stamped commands, the last
  setpoint received at each frame's arrival (computed from this run's setpoints).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import RosProbe, ros_args, wait_until
from swimmer_msgs.msg import JointSetpoints

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.sim.transmitter import SimTransmitter

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'swimmer_bringup' / 'config'
EPS, PHI = 0.78, 0.25  # [rad] the paper's 3-link gait
TIMEOUT = 30.0
SETTLE = 1.0  # [s] of running gait left out at the start and the end
KEEP_ALL = QoSProfile(
    depth=20000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)


def stamp_seconds(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def summary(errors: np.ndarray) -> dict[str, float]:
    mrad = np.abs(errors) * 1e3
    return {
        'p50': round(float(np.percentile(mrad, 50)), 3),
        'p99': round(float(np.percentile(mrad, 99)), 3),
        'max': round(float(mrad.max()), 3),
        'rms_percent_of_eps': round(float(np.sqrt(np.mean(errors**2)) / EPS * 100), 3),
    }


def intended(s: np.ndarray) -> np.ndarray:
    """The joints at gait phase s (..., 2) [rad], from the Gait message's formula."""
    return EPS * np.stack([np.cos(s - PHI / 2), np.cos(s + PHI / 2)], axis=-1)


def run(seconds: float, frequency: float) -> dict:
    calibration = load_calibration(CONFIG / 'servos_3link.yaml')
    wire: list[tuple[float, tuple[int, ...]]] = []
    transmitter = SimTransmitter(
        calibration, clock=time.time, on_frame=lambda frame, t: wire.append((t, frame.channels))
    )
    port = transmitter.start()
    probe = RosProbe('bench_timed_setpoints')
    setpoints = probe.collect(JointSetpoints, '/swimmer/joint_setpoints', KEEP_ALL, stamped=True)
    procs = [
        subprocess.Popen(
            [sys.executable, '-m', f'swimmer_{package}.nodes.{node}', *ros_args(*params)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for package, node, params in (
            (
                'driver',
                'servo_driver',
                (
                    f'calibration:={CONFIG / "servos_3link.yaml"}',
                    f'port:={port}',
                    'arm_on_start:=true',
                ),
            ),
            (
                'model',
                'gait_generator',
                (
                    f'robot_config:={CONFIG / "robot_3link.yaml"}',
                    'autostart:=true',
                    f'amplitude:={EPS}',
                    f'phase:={PHI}',
                    f'frequency:={frequency}',
                    'ramp_cycles:=1',
                ),
            ),
        )
    ]
    try:
        running = [JointSetpoints.STATE_RUNNING]

        def running_seconds() -> float:
            times = [stamp_seconds(m) for _, m in list(setpoints) if m.state in running]
            return times[-1] - times[0] if times else 0.0

        wait_until(lambda: running_seconds() >= seconds + 2 * SETTLE, 'the running gait', 120)
    finally:
        for proc in reversed(procs):
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=TIMEOUT)
        probe.close()
        transmitter.stop()
    return analyse(calibration, setpoints, wire, frequency)


def analyse(calibration, setpoints, wire, frequency: float) -> dict:
    run_ = [(r * 1e-9, m) for r, m in setpoints if m.state == JointSetpoints.STATE_RUNNING]
    stamps = np.array([stamp_seconds(m) for _, m in run_])
    received = np.array([r for r, _ in run_])
    positions = np.array([list(m.position) for _, m in run_])
    omega = 2 * math.pi * frequency
    offset = np.mean(np.unwrap([m.phase for _, m in run_]) - omega * stamps)
    check = np.abs(positions - intended(omega * stamps + offset)).max()
    if check > 1e-6:
        sys.exit(f'the setpoints are not the gait formula ({check:g} rad): cannot judge')
    start, end = stamps[0] + SETTLE, stamps[-1] - SETTLE
    times = np.array([t for t, _ in wire])
    window = (times >= start) & (times <= end)
    angles = np.array([calibration.channels_to_angles(c) for _, c in wire])[window]
    times = times[window]
    error = angles - intended(omega * times + offset)
    # Before: each frame the last setpoint received (it arrives, then waits for the frame).
    last = np.searchsorted(received, times, side='right') - 1
    held = positions[last] - intended(omega * times + offset)
    lags = np.arange(-20.0, 60.0, 0.1) * 1e-3
    rms = [
        np.sqrt(np.mean((angles - intended(omega * (times - lag) + offset)) ** 2)) for lag in lags
    ]
    return {
        'load_average_1min': round(os.getloadavg()[0], 2),
        'frequency_hz': frequency,
        'frames': int(window.sum()),
        'setpoints': len(run_),
        'wire_error_mrad': summary(error),
        'effective_latency_ms': round(float(lags[int(np.argmin(rms))]) * 1e3, 1),
        'held_error_mrad': summary(held),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=8.0, help='running gait judged [s]')
    parser.add_argument('--frequency', type=float, default=0.5, help='gait frequency [Hz]')
    args = parser.parse_args()
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or not os.environ.get(
        'ROS_DOMAIN_ID'
    ):
        sys.exit('set ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST first')
    try:
        print(json.dumps(run(args.seconds, args.frequency), indent=2))
    except TimeoutError as error:
        sys.exit(f'bench_timed_setpoints: {error}')


if __name__ == '__main__':
    main()
