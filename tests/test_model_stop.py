"""The model node's stop: its last states get the cycle the gait's phase gives them.

A session stops the gait generator and the model together. The model's last states wait for
a setpoint at or after their time, and the gait generator may still send one while the model
is stopping: a replay of the recording, which holds that setpoint, labels those states with
the next cycle. Here a real model node is fed over DDS by this test: a 0.5 Hz gait's
setpoints (50 Hz) and states (100 Hz) up to just before a cycle boundary, states past it,
then SIGINT, then the setpoint after the boundary. The expected cycle of each state is the
gait's own (phase 2 pi f t), not anything the model computed.
"""

import contextlib
import math
import signal
import time
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from swimmer_msgs.msg import JointSetpoints, ModelPrediction, SwimmerState

from swimmer_model.config.robot import load_robot
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.ros.stamps import seconds_stamp

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
ROBOT = INSTALL / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
MODEL = INSTALL / 'swimmer_model' / 'lib' / 'swimmer_model' / 'model'
NS = '/model_stop'
FREQUENCY = 0.5  # [Hz]: a cycle boundary every 2 s
SETPOINT_PERIOD, STATE_PERIOD = 0.02, 0.01  # [s]
BOUNDARY = 2.0  # [s] after the gait's start: where cycle 1 ends and cycle 2 begins
AHEAD = 5.0  # [s] stamps ahead of the clock: the node's expiry (0.2 s) never releases a state
TIMEOUT = 30.0
BURST = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # all sent at once

pytestmark = pytest.mark.ros


def cycle_of(t: float) -> int:
    """The gait's cycle counter at t [s] after its start: 1 in the first cycle."""
    return 1 + math.floor(FREQUENCY * t)


def setpoint(t0: float, t: float) -> JointSetpoints:
    msg = JointSetpoints(
        cycle=cycle_of(t),
        gait_id='stop-1',
        state=JointSetpoints.STATE_RUNNING,
        phase=(2 * math.pi * FREQUENCY * t) % (2 * math.pi),
    )
    msg.gait.frequency = FREQUENCY
    msg.header.stamp = seconds_stamp(t0 + t)
    return msg


def test_states_waiting_at_the_stop_take_the_cycle_of_the_setpoint_sent_meanwhile(spawn, ros_probe):
    robot = load_robot(ROBOT)
    gait = ThreeLinkHarmonic(0.78, 1.2, omega=2 * math.pi * FREQUENCY)
    node = ros_probe.node
    states = node.create_publisher(SwimmerState, f'{NS}/state', BURST)
    setpoints = node.create_publisher(JointSetpoints, f'{NS}/joint_setpoints', BURST)
    received = ros_probe.collect(
        ModelPrediction,
        f'{NS}/prediction',
        QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE),
    )
    model = spawn(
        MODEL,
        *('--ros-args', '-r', f'__ns:={NS}'),
        *('-p', f'robot_config:={ROBOT}', '-p', 'outline_rate:=0.0'),
    )
    ros_probe.wait_until(
        lambda: (
            states.get_subscription_count()
            and setpoints.get_subscription_count()
            and ros_probe.matched_publishers(f'{NS}/prediction')
        ),
        'the model node to match',
        TIMEOUT,
    )
    t0 = time.time() + AHEAD
    last_setpoint = BOUNDARY - SETPOINT_PERIOD  # the last one of cycle 1
    times = [0.005 + STATE_PERIOD * j for j in range(205)]  # to 2.045 s, clear of the boundary
    for k in range(round(last_setpoint / SETPOINT_PERIOD) + 1):
        setpoints.publish(setpoint(t0, k * SETPOINT_PERIOD))
    for t in times:
        msg = SwimmerState(
            valid=True,
            joint_names=list(robot.joint_names),
            joint_angles=gait.theta(t).tolist(),
            joint_rates=gait.theta_dot(t).tolist(),
        )
        msg.header.stamp = seconds_stamp(t0 + t)
        msg.body_pose.x, msg.body_pose.y = 2.0, 0.75
        states.publish(msg)
    covered = sum(t <= last_setpoint for t in times)
    ros_probe.wait_until(lambda: len(received) >= covered, f'{covered} predictions', TIMEOUT)
    time.sleep(0.3)
    assert len(received) == covered  # the states after the last setpoint wait for the next

    model.send_signal(signal.SIGINT)
    time.sleep(0.1)  # the model is stopping when the gait generator sends its last setpoint
    setpoints.publish(setpoint(t0, times[-1] - STATE_PERIOD / 2))
    node.destroy_publisher(setpoints)  # the gait generator gone
    out, _ = model.communicate(timeout=TIMEOUT)
    assert model.returncode == 0, out
    with contextlib.suppress(TimeoutError):  # what is missing is said below
        ros_probe.wait_until(lambda: len(received) >= len(times), 'every prediction', 5.0)

    labelled = {
        round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 - t0, 3): m.cycle for m in received
    }
    assert len(received) == len(times) and sorted(labelled) == [round(t, 3) for t in times]
    assert {t: labelled[round(t, 3)] for t in times} == {t: cycle_of(t) for t in times}
    assert sum(cycle_of(t) == 2 for t in times) == 5  # the states past the boundary
