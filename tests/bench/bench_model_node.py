"""Benchmark: the model node's per-message processing time at the mocap rate.

    ros_ws/swimmer exec python tests/bench/bench_model_node.py [--seconds 20]

Feeds a real ModelNode (rclpy, publishers live) SwimmerState messages of the 3-link
prototype swimming the paper's gait, sampled at 100 Hz, and the 50 Hz setpoints that mark
its cycles, calling the subscription callbacks directly so only the node's own work is
timed: the message fields, both pose integrators, the cycle bookkeeping and publishing.
A state is processed in the callback that releases it (its own, or the next setpoint's);
each callback's time is shared among the states it processed. Prints JSON: p50, p99 and
max per state [ms] and the share of the 10 ms budget used.
"""

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from ros_probe import ros_args
from swimmer_msgs.msg import JointSetpoints, SwimmerState

from swimmer_model.config.robot import load_robot
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.nodes.model import ModelNode
from swimmer_model.physics.simulate import predict_history
from swimmer_model.ros.stamps import seconds_stamp

RATE = 100.0  # Hz, the mocap rate
FREQUENCY = 0.25  # Hz, the paper's 3-link run
CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'


def timed(node: ModelNode, callback, msg, times: list[float]) -> None:
    """Run one callback; its time shared among the states it predicted (0, 1 or more)."""
    before = node.published
    started = time.perf_counter()
    callback(msg)
    elapsed = time.perf_counter() - started
    states = node.published - before
    times.extend([elapsed / states] * states if states else [])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated run length')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    robot = load_robot(CONFIG)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
    t = np.arange(0.0, args.seconds, 1.0 / RATE)
    truth = predict_history(
        robot.swimmer.with_delta(0.05), t, gait.theta(t), gait.theta_dot(t), pose0=(2.0, 0.75, 0.0)
    )
    rclpy.init(
        args=[
            *ros_args(f'robot_config:={CONFIG}', 'outline_rate:=0.0'),
        ]
    )
    node = ModelNode()
    times = []
    for i, ti in enumerate(t):
        msg = SwimmerState(
            valid=True,
            joint_names=list(robot.joint_names),
            joint_angles=gait.theta(ti).tolist(),
            joint_rates=gait.theta_dot(ti).tolist(),
        )
        msg.header.stamp = seconds_stamp(ti)
        msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta = map(float, truth.pose[i])
        timed(node, node.on_state, msg, times)
        if i % int(RATE / 50) == 0:  # setpoints at 50 Hz, after the states they cover
            sp = JointSetpoints(
                cycle=int(ti * FREQUENCY),
                gait_id='bench-1',
                phase=(2 * math.pi * FREQUENCY * ti) % (2 * math.pi),
            )
            sp.header.stamp = seconds_stamp(ti)
            timed(node, node.on_setpoints, sp, times)
    node.destroy_node()
    rclpy.shutdown()
    ms = np.array(times) * 1e3
    print(
        json.dumps(
            {
                'states': int(t.size),
                'timed': int(ms.size),
                'rate_hz': RATE,
                'processing_ms': {
                    'p50': round(float(np.percentile(ms, 50)), 4),
                    'p99': round(float(np.percentile(ms, 99)), 4),
                    'max': round(float(ms.max()), 4),
                },
                'budget_share_p99': round(float(np.percentile(ms, 99)) / (1e3 / RATE), 4),
                'target_p99_ms': 1.0,
            },
            indent=2,
        )
    )


if __name__ == '__main__':
    sys.exit(main())
