#!/usr/bin/env python3
"""mocap_bridge latency and throughput: NatNet frame sent on loopback -> SwimmerState received.

    ros_ws/swimmer exec python tests/bench/bench_mocap.py [--seconds 10]

Three processes, as in the lab: a NatNet server (natnet/server.py, unicast, a 3-link swimmer
through the library's kinematics) that records when it hands each frame to the socket, the
mocap_bridge node (default parameters: 25-frame smoothing), and this process subscribing to
/swimmer/state. Times are the system clock: the send time is taken when the server asks for
the frame's poses, just before encoding (so latencies are upper bounds); a state's arrival is
the DDS reception time of the subscriber's reader (MessageInfo received_timestamp), and its
dispatch the time the subscriber's Python callback runs (adding rclpy's executor).
Per rate (100 Hz, the lab's, and 360 Hz, Motive's fastest) prints JSON: frames sent vs states
received in the measured window, latency to arrival and to dispatch, p50/p99/max [ms], the
bridge's CPU use [% of one core], and whether it keeps up; then the bridge's own work per
frame in process (decode, frame check, clock, tracker, message), p50/p99/max [ms].
Targets: p99 (to arrival) under 2 ms at 100 Hz; keeping up at 360 Hz.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOURCES = [str(ROOT / 'swimmer_driver'), str(ROOT / 'swimmer_model')]
sys.path[:0] = SOURCES  # benchmark the working tree's code, installed or not

import numpy as np  # noqa: E402

from swimmer_model.units import NS_PER_S  # noqa: E402

CONFIG = ROOT / 'swimmer_bringup' / 'config'
RATES = (100.0, 360.0)  # [Hz]
WARM_UP = 2.0  # [s] after the first state, before measuring
DRAIN = 1.0  # [s] after the measured window, for the last states to arrive
TARGET_P99 = 2e-3  # [s] at 100 Hz
KEEP_UP = 0.99  # states received per frame sent, at least
SUBSCRIBER_DEPTH = 10_000  # [messages]
MS_PER_NS = 1e-6


def serve(rate: float) -> None:
    """Sender process: stream until SIGINT, then print {frame: send time [ns]} as JSON."""
    from swimmer_driver.natnet.frame import RigidBody
    from swimmer_driver.natnet.server import NatNetServer, ServerConfig
    from swimmer_driver.sim.markers import MocapBody, MotiveView
    from swimmer_model.config.robot import load_robot
    from swimmer_model.gaits.families import ThreeLinkHarmonic
    from swimmer_model.physics import se2
    from swimmer_model.physics.kinematics import link_poses
    from swimmer_model.ros.stop_signals import on_stop_signal

    swimmer = load_robot(CONFIG / 'robot_3link.yaml').swimmer
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * 0.25)
    bodies = [MocapBody(k, f'link_{k + 1}', k + 1) for k in range(3)]
    view = MotiveView(swimmer, bodies, rate)
    sent: dict[int, int] = {}

    def poses(frame: int, t: float) -> tuple[RigidBody, ...]:
        links = se2.compose((2.0, 0.75, 0.3 * t), link_poses(swimmer, gait.theta(t)))
        observed = view.observe(links)
        sent[frame] = time.time_ns()
        return observed

    stop = threading.Event()
    on_stop_signal(lambda _sig: stop.set())
    server = NatNetServer(
        view.descriptions(), poses, ServerConfig(rate_hz=rate, command_port=0, multicast=False)
    )
    with server:
        print(server.command_port, flush=True)
        stop.wait()
    print(json.dumps(sent), flush=True)


def cpu_seconds(pid: int) -> float:
    """User plus system CPU time [s] of a process so far."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def measure(rate: float, seconds: float, env: dict[str, str]) -> dict:
    """One run at `rate` [Hz]: sender, bridge and this subscriber."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from ros_probe import RosProbe, ros_args, wait_until
    from swimmer_msgs.msg import SwimmerState

    sender = subprocess.Popen(
        [sys.executable, __file__, '--serve', str(rate)], stdout=subprocess.PIPE, text=True, env=env
    )
    port = int(sender.stdout.readline())
    bridge = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'swimmer_driver.nodes.mocap_bridge',
            *ros_args(
                f'robot_config:={CONFIG / "robot_3link.yaml"}',
                f'mocap_config:={CONFIG / "mocap_3link.yaml"}',
                f'command_port:={port}',
            ),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    probe = RosProbe('bench_mocap')
    received: dict[int, tuple[int, int]] = {}  # frame -> (arrival, dispatch) [ns]

    def on_state(msg: SwimmerState, info: dict) -> None:
        received.setdefault(msg.frame_number, (info['received_timestamp'], time.time_ns()))

    # A queue deep enough that a stall of this process loses nothing: losses are the bridge's.
    qos = QoSProfile(depth=SUBSCRIBER_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    probe.node.create_subscription(SwimmerState, '/swimmer/state', on_state, qos)
    try:
        wait_until(lambda: received, 'the first SwimmerState', 30.0)
        time.sleep(WARM_UP)
        start_ns, cpu_start = time.time_ns(), cpu_seconds(bridge.pid)
        time.sleep(seconds)
        end_ns, cpu_end = time.time_ns(), cpu_seconds(bridge.pid)
        time.sleep(DRAIN)
    finally:
        sender.send_signal(signal.SIGINT)
        sent = {int(k): v for k, v in json.loads(sender.communicate(timeout=10)[0]).items()}
        bridge.send_signal(signal.SIGINT)
        bridge.communicate(timeout=10)
        probe.close()
    window = [f for f, t in sent.items() if start_ns <= t < end_ns]
    latencies = (
        np.array([np.subtract(received[f], sent[f]) for f in window if f in received]) * MS_PER_NS
    )
    states = len(latencies)
    return {
        'rate_hz': rate,
        'frames_sent': len(window),
        'states_received': states,
        'keeps_up': bool(states >= KEEP_UP * len(window)),
        'latency_to_arrival_ms': percentiles(latencies[:, 0]),
        'latency_to_dispatch_ms': percentiles(latencies[:, 1]),
        'bridge_cpu_percent': round(
            100.0 * (cpu_end - cpu_start) * NS_PER_S / (end_ns - start_ns), 1
        ),
    }


def pipeline_cost(frames: int) -> dict:
    """The bridge's own work per frame, in process and without DDS: decode, frame check,
    clock, planar fit, tracker (25-frame smoothing) and the SwimmerState message, for a
    3-link swimmer at 360 Hz."""
    from std_msgs.msg import Header

    from swimmer_driver.mocap.mapping import MocapMapping, RigidBodyEntry
    from swimmer_driver.mocap.natnet_input import FrameConverter, NatNetInput
    from swimmer_driver.mocap.tracker import SwimmerTracker
    from swimmer_driver.natnet.client import ClientConfig
    from swimmer_driver.natnet.frame import Frame, RigidBody
    from swimmer_driver.natnet.packet import decode_packet, encode_packet
    from swimmer_driver.natnet.version import Version
    from swimmer_driver.nodes.mocap_bridge import state_message

    version, period_ns = Version(4, 1), round(NS_PER_S / 360.0)
    mapping = MocapMapping('y', tuple(RigidBodyEntry(link=k, id=k + 1) for k in range(3)))
    tracker = SwimmerTracker(3, 1, 25)

    def sink(sample, stamp_ns: int) -> None:
        state_message(tracker.update(sample), Header(frame_id='pool'), ['joint_1', 'joint_2'])

    natnet = NatNetInput(ClientConfig(), FrameConverter(mapping, 3), sink, int)

    def packet(n: int) -> bytes:
        yaws = [0.1 * k + 0.5 * math.sin(n / 60.0 + k) for k in range(3)]
        bodies = tuple(
            RigidBody(k + 1, (0.3 * k, 0.0, 0.0), (0.0, math.sin(y / 2), 0.0, math.cos(y / 2)))
            for k, y in enumerate(yaws)
        )
        return encode_packet(Frame(n, rigid_bodies=bodies, timestamp=n / 360.0), version)

    packets = [packet(n) for n in range(frames)]
    times = np.empty(frames)
    for n, data in enumerate(packets):
        started = time.perf_counter_ns()
        natnet.handle([decode_packet(data, version)], n * period_ns + 1_000_000, None, NS_PER_S)
        times[n] = time.perf_counter_ns() - started
    assert tracker.stats.frames == frames and natnet.check.dropped_total == 0
    return {'frames': frames, **percentiles(times * MS_PER_NS)}


def percentiles(values: np.ndarray) -> dict[str, float]:
    return {
        'p50': round(float(np.percentile(values, 50)), 3),
        'p99': round(float(np.percentile(values, 99)), 3),
        'max': round(float(values.max()), 3),
    }


PIPELINE_FRAMES = 3600  # ten seconds at 360 Hz


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='measured time per rate')
    parser.add_argument('--serve', type=float, help=argparse.SUPPRESS)  # the sender process
    args = parser.parse_args()
    if args.serve:
        serve(args.serve)
        return
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join(
            SOURCES + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]
        ),
    )
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(5, 95)))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    try:
        runs = [measure(rate, args.seconds, env) for rate in RATES]
    except TimeoutError as error:
        sys.exit(f'bench_mocap: {error}')
    at_100 = runs[0]['latency_to_arrival_ms']['p99'] * 1e-3
    print(
        json.dumps(
            {
                'benchmark': 'mocap_bridge NatNet -> /swimmer/state',
                'machine': {'cpus': os.cpu_count(), 'python': platform.python_version()},
                'runs': runs,
                'pipeline_per_frame_ms': pipeline_cost(PIPELINE_FRAMES),
                'targets': {'p99_latency_ms_at_100hz': TARGET_P99 * 1e3, 'keeps_up_at_360hz': True},
                'meets_targets': bool(at_100 < TARGET_P99 and runs[1]['keeps_up']),
            },
            indent=2,
        )
    )


if __name__ == '__main__':
    main()
