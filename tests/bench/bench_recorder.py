"""Recorder throughput without loss, for messages the size of a 5-link SwimmerState.

    ros_ws/swimmer exec python tests/bench/bench_recorder.py [--seconds 3] [--rates ...]

(with ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST set). For each publish rate
(0 = as fast as the publisher can), three processes: the recorder node (default parameters,
recording the one bench topic), a publisher (this script with --publish: raw CDR of a 5-link
SwimmerState, each with its own frame number, reliable, depth 1000) and this process,
which then reads the file. Prints one JSON object: per rate the messages sent and recorded,
lost (sent - recorded), duplicates or gaps in the frame numbers, recorded messages/s and
MB/s (of message data, over the publishing time), file size and the recorder's CPU time
(its start included);
and the highest recorded rate with nothing lost against the 5000 messages/s target.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOURCES = [str(ROOT / 'swimmer_bringup'), str(ROOT / 'swimmer_model')]
sys.path[:0] = SOURCES  # benchmark the working tree's code, installed or not

TOPIC = '/bench_recorder/state'
RATES = (2000.0, 5000.0, 10000.0, 20000.0, 40000.0, 0.0)  # [messages/s], 0 = flat out
TARGET = 5000.0  # [messages/s] sustained, nothing lost
LINKS = 5
MATCH_TIMEOUT = 20.0  # [s]
SETTLE = 0.5  # [s] after matching before publishing; after publishing before stopping
STOP_TIMEOUT = 60.0  # [s] for the recorder to write what it holds and close the file


def state_template() -> tuple[bytes, int]:
    """A 5-link SwimmerState as CDR, and the byte offset of its frame number."""
    from rclpy.serialization import serialize_message
    from swimmer_msgs.msg import LinkPose, SwimmerState

    def serialized(frame: int) -> bytes:
        message = SwimmerState(frame_number=frame, valid=True, latency=0.004)
        message.header.frame_id = 'pool'
        message.joint_names = [f'joint_{k}' for k in range(1, LINKS)]
        message.joint_angles = [0.1 * k for k in range(1, LINKS)]
        message.joint_rates = [0.2 * k for k in range(1, LINKS)]
        message.links = [LinkPose(x=0.1 * k, y=0.2, yaw=0.3, valid=True) for k in range(LINKS)]
        message.links_raw = list(message.links)
        return serialize_message(message)

    zero, one = serialized(0), serialized(1)
    offset = next(i for i, (a, b) in enumerate(zip(zero, one, strict=True)) if a != b)
    return zero, offset


def publish(rate: float, seconds: float) -> None:
    """The publisher process: frames 0, 1, ... at rate (0: flat out); prints JSON counts."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from ros_probe import RosProbe
    from swimmer_msgs.msg import SwimmerState

    probe = RosProbe('bench_recorder_publisher')
    publisher = probe.node.create_publisher(
        SwimmerState, TOPIC, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    try:
        probe.wait_until(publisher.get_subscription_count, 'the recorder', MATCH_TIMEOUT)
    except TimeoutError:
        sys.exit('publisher: the recorder did not subscribe')
    time.sleep(SETTLE)
    template, offset = state_template()
    data = bytearray(template)
    sent = 0
    start = time.monotonic()
    end = start + seconds
    while (now := time.monotonic()) < end:
        due = int((now - start) * rate) + 1 if rate else sent + 100
        while sent < due:
            struct.pack_into('<Q', data, offset, sent)
            publisher.publish(bytes(data))
            sent += 1
        if rate:
            time.sleep(0.0005)
    elapsed = time.monotonic() - start
    print(json.dumps({'sent': sent, 'seconds': elapsed, 'bytes': len(template)}), flush=True)
    time.sleep(SETTLE)  # let reliable retransmissions finish before the writer goes
    probe.close()


def measure(rate: float, seconds: float, directory: Path) -> dict:
    """One recorder, one publisher at rate: what was sent against what is in the file."""
    import psutil
    from mcap.reader import make_reader

    _, offset = state_template()
    output = directory / f'rate_{int(rate)}.mcap'
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(SOURCES + [os.environ.get('PYTHONPATH', '')]))
    recorder = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'swimmer_bringup.nodes.recorder',
            '--ros-args',
            '-p',
            f'output:={output}',
            '-p',
            f'topics:=[{TOPIC}]',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        cpu = psutil.Process(recorder.pid)
        publisher = subprocess.run(
            [sys.executable, __file__, '--publish', str(rate), '--seconds', str(seconds)],
            capture_output=True,
            text=True,
            env=env,
            timeout=MATCH_TIMEOUT + seconds + 30,
        )
        times = cpu.cpu_times()
        if publisher.returncode != 0:
            raise RuntimeError(f'publisher failed: {publisher.stderr.strip()[-500:]}')
        counts = json.loads(publisher.stdout.strip().splitlines()[-1])
        time.sleep(SETTLE)
        recorder.send_signal(signal.SIGINT)
        log = recorder.communicate(timeout=STOP_TIMEOUT)[0]
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
    if recorder.returncode != 0:
        raise RuntimeError(f'recorder exited with {recorder.returncode}: {log[-500:]}')
    with open(output, 'rb') as stream:
        reader = make_reader(stream)
        frames = [
            struct.unpack_from('<Q', m.data, offset)[0]
            for _, _, m in reader.iter_messages(log_time_order=False)
        ]
    recorded = len(frames)
    data_bytes = recorded * counts['bytes']
    return {
        'target_rate': rate or 'max',
        'sent': counts['sent'],
        'publish_rate': round(counts['sent'] / counts['seconds']),
        'recorded': recorded,
        'lost': counts['sent'] - recorded,
        'out_of_sequence': sum(1 for i, f in enumerate(frames) if f != i),
        'recorded_msgs_per_s': round(recorded / counts['seconds']),
        'recorded_MB_per_s': round(data_bytes / counts['seconds'] / 1e6, 2),
        'message_bytes': counts['bytes'],
        'file_bytes': output.stat().st_size,
        'recorder_cpu_s': round(times.user + times.system, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=3.0, help='publishing time per rate')
    parser.add_argument(
        '--rates',
        type=float,
        nargs='+',
        default=RATES,
        help='publish rates [messages/s], 0 = as fast as possible',
    )
    parser.add_argument('--publish', type=float, metavar='RATE', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish is not None:
        publish(args.publish, args.seconds)
        return
    try:
        with tempfile.TemporaryDirectory() as directory:
            runs = [measure(rate, args.seconds, Path(directory)) for rate in args.rates]
    except (RuntimeError, subprocess.TimeoutExpired) as error:
        sys.exit(f'bench_recorder: {error}')
    lossless = [
        r['recorded_msgs_per_s'] for r in runs if r['lost'] == 0 and r['out_of_sequence'] == 0
    ]
    best = max(lossless, default=0)
    print(
        json.dumps(
            {
                'benchmark': 'recorder',
                'seconds_per_rate': args.seconds,
                'runs': runs,
                'sustained_lossless_msgs_per_s': best,
                'sustained_lossless_MB_per_s': round(best * runs[0]['message_bytes'] / 1e6, 2),
                'target_msgs_per_s': TARGET,
                'meets_target': best >= TARGET,
            },
            indent=2,
        )
    )


if __name__ == '__main__':
    main()
