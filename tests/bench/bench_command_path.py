"""Benchmark of the command path: setpoint publish -> servo_driver -> bytes on a pty.

    ros_ws/swimmer exec python tests/bench/bench_command_path.py [--duration S] [--rate HZ]
        [--foxglove]

(with ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST set).
A peer process publishes setpoints with distinct positions at --rate, stamped with their
publish time (system clock); servo_driver runs as its own process at its default frame
period; this process holds the pty master (the simulated transmitter's reader thread
stamps each decoded frame's arrival) and listens to /swimmer/joint_setpoints and
/swimmer/servo_frames. Prints one JSON object; times in ms:

- latency: publish -> first frame on the wire carrying the new channels. Includes the wait
  for the next frame, up to one frame period by design (frames go out on a fixed period,
  whatever the setpoint rate).
- publish_to_write / write_to_wire: the same split at the driver's write stamp (ServoFrame).
- delivery: publish -> receipt by this process's subscriber (DDS, as the driver sees it).
- wait: publish_to_write - delivery, the time a setpoint waits in the core for its frame.
- latency_minus_wait: delivery + write_to_wire, the path's own latency.
- jitter: |frame interval - frame period|, from the driver's write stamps and as the
  reader saw the frames arrive.

--foxglove: the live bridge runs too, as its own process, with a WebSocket client watching
every topic; `foxglove_bridge` adds its CPU share of one core over the setpoint stream and
the messages the client received.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import RosProbe, ros_args, wait_until
from swimmer_msgs.msg import JointSetpoints, ServoFrame

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.sim.transmitter import SimTransmitter

ROOT = Path(__file__).resolve().parents[2]
SERVOS = ROOT / 'swimmer_bringup' / 'config' / 'servos_3link.yaml'
PEER = Path(__file__).with_name('setpoint_stream_peer.py')
sys.path.insert(0, str(ROOT / 'tests'))  # the tests' Foxglove client
from foxglove_ws_client import WatchingClient  # noqa: E402

BRIDGE = ('-m', 'swimmer_bringup.nodes.foxglove_bridge', '--ros-args', '-p', 'port:=0')
LATENCY_TARGET_MS = 5.0  # p99
JITTER_TARGET_MS = 2.0  # p99
SWITCH_INTERVAL = 0.0005  # [s] so the reader thread gets the GIL promptly from the listener
TIMEOUT = 30.0
MATCH_WINDOW = 2.0  # setpoint periods after its publish in which a setpoint's frame is sought
KEEP_ALL = QoSProfile(
    depth=10000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)


def stamp_seconds(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def summary(values_s) -> dict[str, float]:
    """p50, p99 and max in ms."""
    ms = np.asarray(values_s) * 1e3
    return {
        'p50': round(float(np.percentile(ms, 50)), 3),
        'p99': round(float(np.percentile(ms, 99)), 3),
        'max': round(float(ms.max()), 3),
    }


class Listener:
    """Setpoints with their receipt time [ns, system clock] and servo frames, every one."""

    def __init__(self, probe: RosProbe) -> None:
        self.setpoints = probe.collect(
            JointSetpoints, '/swimmer/joint_setpoints', KEEP_ALL, stamped=True
        )
        self.frames: list[ServoFrame] = probe.collect(ServoFrame, '/swimmer/servo_frames', KEEP_ALL)


class WatchedBridge:
    """The live bridge process with a client watching every topic; its CPU over a window."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, *BRIDGE], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
        )
        url = None
        for line in self.proc.stdout:
            if 'serving ws://' in line:
                url = line.split()[-1]
                break
        if url is None:
            sys.exit('foxglove_bridge did not start')
        self.client = WatchingClient(url, lambda topic: True).start()
        self.process = psutil.Process(self.proc.pid)
        self.window: tuple[float, float] | None = None

    def cpu_seconds(self) -> float:
        times = self.process.cpu_times()
        return times.user + times.system

    def begin(self) -> None:
        self.window = (self.cpu_seconds(), time.monotonic())

    def end(self) -> dict:
        cpu, started = self.window
        share = (self.cpu_seconds() - cpu) / (time.monotonic() - started)
        self.client.stop()
        self.proc.send_signal(signal.SIGINT)
        self.proc.communicate(timeout=TIMEOUT)
        received = {topic: len(items) for topic, items in self.client.received.items()}
        return {
            'cpu_share_of_one_core': round(share, 4),
            'client_messages': sum(received.values()),
            'client_topics': received,
            'subscriptions_retried': self.client.retries,
        }


def run(duration: float, rate: float, foxglove: bool = False) -> dict:
    calibration = load_calibration(SERVOS)
    bridge = WatchedBridge() if foxglove else None
    wire: list[tuple[float, tuple[int, ...]]] = []
    transmitter = SimTransmitter(
        calibration, clock=time.time, on_frame=lambda frame, t: wire.append((t, frame.channels))
    )
    port = transmitter.start()
    probe = RosProbe('bench_command_path')
    listener = Listener(probe)
    driver = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'swimmer_driver.nodes.servo_driver',
            *ros_args(
                f'calibration:={SERVOS}',
                f'port:={port}',
                'arm_on_start:=true',
                'watchdog_timeout:=0.5',
            ),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        wait_until(lambda: listener.frames, 'the first servo frame', TIMEOUT)
        if bridge is not None:
            wait_until(lambda: bridge.client.received, 'the bridge to forward', TIMEOUT)
            bridge.begin()
        # The peer starts once every subscriber has matched (the driver, this listener and,
        # watched, the bridge): with fewer it may start before this listener matched.
        subscribers = 2 if bridge is None else 3
        peer = subprocess.run(
            [sys.executable, str(PEER), str(rate), str(duration), str(subscribers)],
            capture_output=True,
            text=True,
            timeout=duration + TIMEOUT,
        )
        if peer.returncode:
            sys.exit(f'setpoint peer failed: {peer.stderr.strip()}')
        sent = int(peer.stdout.split()[-1])
        bridge_figures = bridge.end() if bridge is not None else None
        try:
            wait_until(lambda: len(listener.setpoints) >= sent, f'{sent} setpoints', TIMEOUT)
        except TimeoutError as error:
            raise TimeoutError(f'{error} (received {len(listener.setpoints)})') from None
        # Stop while the last setpoints are still fresh: the later frames hold the pose.
        driver.send_signal(signal.SIGINT)
        out, _ = driver.communicate(timeout=TIMEOUT)
        published = int(out.split()[-4])  # servo_driver: published N messages on ...
        # Frame i carries sequence i; those published before discovery matched this listener
        # are not delivered (volatile): wait for the rest.
        missed = listener.frames[0].sequence - 1
        wait_until(
            lambda: len(listener.frames) >= published - missed,
            f'{published - missed} servo frames',
            TIMEOUT,
        )
    finally:
        if driver.poll() is None:
            driver.kill()
        if bridge is not None and bridge.proc.poll() is None:
            bridge.proc.kill()
        probe.close()
        transmitter.stop()
    result = analyse(calibration, listener, wire, rate)
    if bridge_figures is not None:
        result['foxglove_bridge'] = bridge_figures
    return result


def analyse(calibration, listener: Listener, wire, rate: float) -> dict:
    frames = list(listener.frames)
    # The echo is frame-for-frame what the reader decoded: wire[i] is the frame of sequence
    # i + 1 (the listener may have joined after the first few).
    echo_ok = all(tuple(f.channels) == wire[f.sequence - 1][1] for f in frames)
    write_times = np.array([stamp_seconds(f) for f in frames])
    arrivals = np.array([wire[f.sequence - 1][0] for f in frames])
    channels = [tuple(f.channels) for f in frames]
    latency, publish_to_write, write_to_wire, delivery = [], [], [], []
    for received_ns, msg in listener.setpoints:
        published, received = stamp_seconds(msg), received_ns * 1e-9
        target = calibration.angles_to_channels(msg.position).channels
        # Its frame comes before the next setpoint's (one setpoint period) plus a margin.
        start, end = np.searchsorted(write_times, [published, published + MATCH_WINDOW / rate])
        index = next((i for i in range(start, end) if channels[i] == target), None)
        if index is None:
            continue
        latency.append(arrivals[index] - published)
        publish_to_write.append(write_times[index] - published)
        write_to_wire.append(arrivals[index] - write_times[index])
        delivery.append(received - published)
    latency, publish_to_write = np.array(latency), np.array(publish_to_write)
    write_to_wire, delivery = np.array(write_to_wire), np.array(delivery)
    write_jitter = np.abs(np.diff(write_times) - FRAME_PERIOD)
    wire_jitter = np.abs(np.diff(arrivals) - FRAME_PERIOD)
    path = delivery + write_to_wire
    result = {
        'load_average_1min': round(os.getloadavg()[0], 2),  # other work on the machine
        'setpoint_rate_hz': rate,
        'frame_period_ms': FRAME_PERIOD * 1e3,
        'setpoints': len(listener.setpoints),
        'matched': len(latency),
        'frames': len(frames),
        'echo_equals_wire': echo_ok,
        'latency': summary(latency),
        'publish_to_write': summary(publish_to_write),
        'write_to_wire': summary(write_to_wire),
        'delivery': summary(delivery),
        'wait': summary(publish_to_write - delivery),
        'latency_minus_wait': summary(path),
        'mean_frame_period_ms': round(float(np.mean(np.diff(write_times))) * 1e3, 4),
        'jitter': {'write_stamps': summary(write_jitter), 'wire': summary(wire_jitter)},
    }
    result['targets'] = {
        'latency_p99_under_5ms': result['latency']['p99'] < LATENCY_TARGET_MS,
        'latency_minus_wait_p99_under_5ms': result['latency_minus_wait']['p99'] < LATENCY_TARGET_MS,
        'jitter_p99_under_2ms': result['jitter']['write_stamps']['p99'] < JITTER_TARGET_MS,
    }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='seconds of setpoints')
    parser.add_argument('--rate', type=float, default=50.0, help='setpoint rate [Hz]')
    parser.add_argument('--foxglove', action='store_true', help='the live bridge on, watched')
    args = parser.parse_args()
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or not os.environ.get(
        'ROS_DOMAIN_ID'
    ):
        sys.exit('set ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST first')
    sys.setswitchinterval(SWITCH_INTERVAL)
    try:
        print(json.dumps(run(args.duration, args.rate, args.foxglove), indent=2))
    except TimeoutError as error:
        sys.exit(f'bench_command_path: {error}')


if __name__ == '__main__':
    main()
