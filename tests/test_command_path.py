"""The command path end to end: gait_generator -> servo_driver -> simulated transmitter on a
real pseudo-terminal, three processes, with this test's node listening on DDS.

What reached the wire (the transmitter's servo log) is exactly what the driver says it wrote
(/swimmer/servo_frames), frame by frame; the simulated servos follow the gait within what
the servo lag and the sampling delays of the path allow; frames come at the set period.
"""

import cmath
import math
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import ros_args, wait_until
from swimmer_msgs.msg import JointSetpoints, ServoFrame

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.sim.servos import DEFAULT_DEADBAND, DEFAULT_TIME_CONSTANT

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CONFIG = Path(__file__).resolve().parents[1] / 'swimmer_bringup' / 'config'
SERVOS = CONFIG / 'servos_3link.yaml'
ROBOT = CONFIG / 'robot_3link.yaml'
CALIBRATION = load_calibration(SERVOS)
AMPLITUDE = 0.78  # [rad] the paper's eps
PHASE = 0.25  # [rad] the paper's phi
FREQUENCY = 0.5  # [Hz]
SETPOINT_RATE = 50.0  # [Hz] the gait generator's default
FRAME_PERIOD = 0.011  # [s] the driver's default
RUNNING_TIME = 3.0  # [s] of full-amplitude gait to judge (1.5 cycles)
LATENCY_ALLOWANCE = 0.02  # [s] DDS delivery and scheduling on a loaded 2-core machine
PERIOD_TOLERANCE = 0.02  # mean frame period within 2 % of the parameter
TIMEOUT = 30.0
DRIVER = ('-m', 'swimmer_driver.nodes.servo_driver')
GAIT = ('-m', 'swimmer_model.nodes.gait_generator')
KEEP_ALL = QoSProfile(
    depth=5000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)


def tracking_error_bounds() -> tuple[float, float]:
    """RMS error [rad] between a sinusoidal joint path and the servo angle, both ends.

    The servo model is a first-order lag (time constant tau) below its rate limit, which
    this gait never reaches (A*w = 2.45 rad/s < 6 rad/s). The path adds a pure delay: the
    setpoint is held until the next one (at most 1/rate), then until the next frame (at
    most one frame period), plus delivery. For theta = A cos(w t) the error of a response
    H(w) = exp(-i w D) / (1 + i w tau) has RMS A/sqrt(2) * |1 - H|. Upper: the longest
    delay plus the deadband; lower: the lag alone, no delay, minus the deadband.
    """
    w, tau = 2 * math.pi * FREQUENCY, DEFAULT_TIME_CONSTANT
    delay = 1 / SETPOINT_RATE + FRAME_PERIOD + LATENCY_ALLOWANCE
    rms = AMPLITUDE / math.sqrt(2)
    upper = rms * abs(1 - cmath.exp(-1j * w * delay) / (1 + 1j * w * tau)) + DEFAULT_DEADBAND
    lower = rms * abs(1 - 1 / (1 + 1j * w * tau)) - DEFAULT_DEADBAND
    return lower, upper


def stamp_seconds(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def stop(proc) -> str:
    """SIGINT a process, check it exits cleanly, return its output."""
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 0, out
    return out


@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
def test_gait_to_servos_through_a_pty(tmp_path, spawn, python, ros_probe):
    setpoints = ros_probe.collect(JointSetpoints, '/swimmer/joint_setpoints', KEEP_ALL)
    frames = ros_probe.collect(ServoFrame, '/swimmer/servo_frames', KEEP_ALL)
    log = tmp_path / 'servos.csv'
    transmitter = spawn(
        python,
        '-m',
        'swimmer_driver.sim.transmitter_main',
        '--calibration',
        str(SERVOS),
        '--log',
        str(log),
    )
    port = transmitter.stdout.readline().split()
    assert port[0] == 'PORT', port
    driver = spawn(
        python,
        *DRIVER,
        *ros_args(
            f'calibration:={SERVOS}',
            f'port:={port[1]}',
            'arm_on_start:=true',
            'watchdog_timeout:=0.5',
        ),
    )
    gait = spawn(
        python,
        *GAIT,
        *ros_args(
            f'robot_config:={ROBOT}',
            'autostart:=true',
            f'amplitude:={AMPLITUDE}',
            f'phase:={PHASE}',
            f'frequency:={FREQUENCY}',
            f'rate:={SETPOINT_RATE}',
        ),
    )

    def running_time() -> float:
        running = [
            stamp_seconds(s) for s in list(setpoints) if s.state == JointSetpoints.STATE_RUNNING
        ]
        return running[-1] - running[0] if running else 0.0

    wait_until(lambda: running_time() >= RUNNING_TIME, f'{RUNNING_TIME} s of running gait', TIMEOUT)
    assert 'gait_generator: published' in stop(gait)
    published = int(stop(driver).split('servo_driver: published ')[1].split()[0])
    stop(transmitter)
    # Volatile: the probe has every frame from the one it matched on, to the last (the
    # return to neutral at shutdown included).
    wait_until(lambda: frames and frames[-1].sequence >= published, 'the last frame', TIMEOUT)
    first = frames[0].sequence
    log_rows = np.loadtxt(log, delimiter=',', skiprows=1, ndmin=2)
    assert len(log_rows) >= published

    # Frame by frame, the wire carries exactly the echo (the log holds the joints' angles
    # the receiver decoded; channel = neutral + counts_per_rad * angle inverts exactly).
    assert [f.sequence for f in frames] == list(range(first, published + 1))
    rows = log_rows[first - 1 : published]  # the frames the probe has
    joints = CALIBRATION.joints
    n = len(joints)
    wire = np.rint(
        rows[:, 1 + n :] * [j.counts_per_rad for j in joints] + [j.neutral for j in joints]
    ).astype(int)
    echo = np.array([[f.channels[j.channel] for j in joints] for f in frames])
    np.testing.assert_array_equal(wire, echo)
    used = {j.channel for j in joints}
    assert {c for f in frames for i, c in enumerate(f.channels) if i not in used} == {1024}
    armed = [f.armed for f in frames]
    assert armed[0] and armed == sorted(armed, reverse=True)  # armed until the shutdown

    # Frames came at the period, on average within 2 %, as the receiver saw them: all of
    # them, from the driver's first (the probe may have matched its publisher late).
    arrivals = log_rows[:published, 0]
    mean_period = (arrivals[-1] - arrivals[0]) / (published - 1)
    assert abs(mean_period - FRAME_PERIOD) <= PERIOD_TOLERANCE * FRAME_PERIOD

    # The servos follow the gait within the lag: servo angles at each frame's arrival
    # (monotonic clock, shared across processes) against the setpoints (system clock).
    offset = time.time() - time.monotonic()
    running = [s for s in setpoints if s.state == JointSetpoints.STATE_RUNNING]
    stamps = np.array([stamp_seconds(s) for s in running])
    reference = np.array([s.position for s in running])
    times = arrivals + offset
    window = (times >= stamps[0]) & (times <= stamps[-1])
    assert window.sum() >= RUNNING_TIME / FRAME_PERIOD * 0.9
    angles = log_rows[:published, 1 : 1 + n][window]
    expected = np.column_stack(
        [np.interp(times[window], stamps, reference[:, k]) for k in range(n)]
    )
    rms = np.sqrt(np.mean((angles - expected) ** 2, axis=0))
    lower, upper = tracking_error_bounds()
    assert np.all(rms <= upper), (rms, upper)
    assert np.all(rms >= lower), (rms, lower)  # the servo model's lag is really in the loop
    assert np.ptp(angles, axis=0) == pytest.approx(2 * AMPLITUDE, rel=0.05)
