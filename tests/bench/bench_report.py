"""The run report on a 1-hour recording: wall time and peak memory.

    ros_ws/swimmer exec python tests/bench/bench_report.py [--hours 1.0] [--keep DIR]

Writes a synthetic recording the way the recorder does (the project's RecordingWriter, real
CDR of swimmer_msgs from rclpy, ros2msg schemas): the 3-link prototype swimming the paper's
gait at 0.25 Hz for --hours, states at 100 Hz (360,000 per hour, with 3-link poses and raw
poses as the bridge fills them, 0.2 % of frames invalid in short bursts), setpoints at
50 Hz, and the robot and session metadata. Then runs the report command on it as its own
process and prints one JSON object: states, file size, the report's wall time and peak
resident memory (ru_maxrss of the child) and CPU time (what a shared, loaded machine does not
inflate), against the targets of 20 s and 2 GB.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SOURCES = [str(ROOT / 'swimmer_bringup'), str(ROOT / 'swimmer_model')]
sys.path[:0] = SOURCES  # benchmark the working tree's code, installed or not

RATE = 100.0  # [Hz] mocap
TICK = 0.02  # [s] setpoints
FREQUENCY = 0.25  # [Hz]
TARGET_S = 20.0
TARGET_BYTES = 2 * 1024**3
CONFIG = ROOT / 'swimmer_bringup' / 'config'
EPOCH = 1_800_000_000.0  # [s] the recording's start


def write_recording(path: Path, hours: float) -> int:
    """The synthetic session; returns the number of states."""
    from rclpy.serialization import serialize_message
    from swimmer_msgs.msg import JointSetpoints, LinkPose, SwimmerState

    from swimmer_model.gaits.families import AmplitudeRamp, ThreeLinkHarmonic
    from swimmer_model.physics import se2
    from swimmer_model.physics.geometry import Swimmer
    from swimmer_model.physics.kinematics import link_poses
    from swimmer_model.physics.simulate import predict_history
    from swimmer_model.recording.message_schemas import MessageDefinitions
    from swimmer_model.recording.writer import RecordingWriter, WriterOptions

    swimmer = Swimmer.prototype_three_link(delta=0.05)
    cycles = int(hours * 3600 * FREQUENCY) - 2
    gait = AmplitudeRamp(
        ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY),
        ramp_cycles=1,
        hold_cycles=cycles,
    )
    t = np.arange(0.0, hours * 3600, 1 / RATE)
    theta, rate = gait.theta(t), gait.theta_dot(t)
    pose = predict_history(swimmer, t, theta, rate, pose0=(2.0, 0.755, 0.0)).pose
    rng = np.random.default_rng(1)
    valid = np.ones(t.size, bool)
    for start in rng.choice(t.size - 10, size=int(t.size * 0.002 / 5), replace=False):
        valid[start : start + 5] = False
    robot, session = CONFIG / 'robot_3link.yaml', CONFIG / 'session_sim_3link.yaml'
    metadata = {
        name: {'path': str(file), 'yaml': file.read_text()}
        for name, file in (('robot', robot), ('session', session))
    }
    writer = RecordingWriter(path, WriterOptions(), metadata)
    definitions = MessageDefinitions()
    state_channel = writer.add_topic(
        '/swimmer/state', definitions.get('swimmer_msgs/msg/SwimmerState')
    )
    setpoint_channel = writer.add_topic(
        '/swimmer/joint_setpoints', definitions.get('swimmer_msgs/msg/JointSetpoints')
    )
    names = ['joint_1', 'joint_2']
    links = se2.compose(pose[:, None, :], link_poses(swimmer, theta))
    ticks = np.arange(0.0, hours * 3600, TICK)
    s = 2 * math.pi * FREQUENCY * ticks
    k = 0
    for i in range(t.size):
        while k < ticks.size and ticks[k] <= t[i]:
            cycle = int(s[k] // (2 * math.pi))
            state = 1 if cycle < 1 else 3 if cycle >= cycles + 1 else 2
            msg = JointSetpoints(
                name=names,
                position=gait.theta(ticks[k]).tolist(),
                velocity=gait.theta_dot(ticks[k]).tolist(),
                phase=float(s[k] % (2 * math.pi)),
                cycle=cycle,
                gait_id='harmonic_3link-1',
                state=state,
            )
            msg.gait.amplitude, msg.gait.phase, msg.gait.frequency = 0.78, 0.25, FREQUENCY
            msg.header.stamp = _stamp(ticks[k])
            ns = int((EPOCH + ticks[k]) * 1e9)
            writer.write(setpoint_channel, ns, ns, serialize_message(msg))
            k += 1
        poses = [LinkPose(x=p[0], y=p[1], yaw=p[2], valid=bool(valid[i])) for p in links[i]]
        msg = SwimmerState(
            frame_number=i,
            valid=bool(valid[i]),
            joint_names=names,
            joint_angles=theta[i].tolist(),
            joint_rates=rate[i].tolist(),
            links=poses,
            links_raw=poses,
            latency=0.004,
        )
        msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta = map(float, pose[i])
        msg.header.stamp = _stamp(t[i])
        msg.header.frame_id = 'pool'
        ns = int((EPOCH + t[i]) * 1e9)
        writer.write(state_channel, ns, ns, serialize_message(msg))
    writer.close()
    return int(t.size)


def _stamp(t: float):
    from builtin_interfaces.msg import Time

    total = EPOCH + t
    sec = int(total)
    return Time(sec=sec, nanosec=min(int(round((total - sec) * 1e9)), 999_999_999))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--hours', type=float, default=1.0, help='recording length (default 1)')
    parser.add_argument('--keep', type=Path, help='write the recording and report here')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        where = args.keep or Path(scratch)
        where.mkdir(parents=True, exist_ok=True)
        recording = where / 'session.mcap'
        started = time.perf_counter()
        states = write_recording(recording, args.hours)
        written = time.perf_counter() - started
        started = time.perf_counter()
        result = subprocess.run(
            [
                sys.executable,
                '-m',
                'swimmer_model.analysis.report',
                recording,
                '--out',
                where / 'report',
            ],
            capture_output=True,
            text=True,
            env={
                **os.environ,
                'PYTHONPATH': ':'.join([*SOURCES, os.environ.get('PYTHONPATH', '')]),
            },
        )
        wall = time.perf_counter() - started
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        peak = usage.ru_maxrss * 1024  # kB on Linux
        print(
            json.dumps(
                {
                    'hours': args.hours,
                    'states': states,
                    'file_mb': round(recording.stat().st_size / 1e6, 1),
                    'writing_s': round(written, 1),
                    'report_exit': result.returncode,
                    'report_s': round(wall, 2),
                    'report_cpu_s': round(usage.ru_utime + usage.ru_stime, 2),
                    'report_peak_rss_mb': round(peak / 2**20, 1),
                    'target_s': TARGET_S,
                    'target_mb': TARGET_BYTES / 2**20,
                    'within_targets': result.returncode == 0
                    and wall < TARGET_S
                    and peak < TARGET_BYTES,
                    'report_stderr': result.stderr[-500:],
                    'report_headline': result.stdout.splitlines()[:3],
                },
                indent=2,
            )
        )
        return 0 if result.returncode == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
