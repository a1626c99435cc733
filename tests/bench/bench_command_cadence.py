"""Benchmark: the command path's cadence in a whole simulated session, idle and beside load.

    ros_ws/swimmer exec python tests/bench/bench_command_cadence.py [--seconds 20]

(the packages of the tree to measure on PYTHONPATH). Runs the simulated 3-link session of
this tree (`python -m swimmer_bringup.session`) with the live bridge on and a WebSocket
client watching every topic, twice: idle, then beside two CPU-bound processes started when
the gait starts and killed at the end. Prints one JSON object, one entry per condition,
over the steady window (from 1 s after the gait started to 0.5 s before the last frame):

- wire_frame_period_ms: p50, p99, max of the interval between the frames the simulated
  receiver got (wire.csv, stamped by the simulated transmitter's reader thread, in a
  process of its own that also runs the pool and Motive: frames read together share a
  stamp); driver_write_period_ms: the same from the servo driver's ServoFrame stamps (each
  frame's transmit time), as recorded;
- failsafes: the simulated receiver's counter over the whole run (sim_hardware.log: the
  preflight's end and the session's end are one each), and the wire's gaps of at least the
  failsafe timeout inside the window (0: none);
- mocap: frames the simulated Motive sent and skipped (the whole run), states the mocap
  bridge published, states recorded, and the frames Motive sent (truth.csv) between the
  first and the last state recorded that are not in the recording (0: every frame received
  was published and recorded; Motive's skipped frames are never sent);
- servo_driver: its frame thread's priority line and its last diagnostics' missed deadlines.
Aim: failsafes in the window 0, frame period p99 under 13 ms, no frame sent missing.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' Foxglove client
from foxglove_ws_client import WatchingClient  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SESSION = ROOT / 'swimmer_bringup' / 'config' / 'session_sim_3link.yaml'
VIEW = ('--set', 'foxglove.enabled=true', '--set', 'foxglove.port=0')
HOG = 'while True: pass'
FAILSAFE_TIMEOUT = 0.1  # [s] the simulated receiver's
PERIOD_TARGET_MS = 13.0  # p99
SETTLE = 1.0  # [s] after the gait started, before the window
TAIL = 0.5  # [s] before the last frame, the end of the window
START_TIMEOUT = 120.0  # [s] for the bridge and the gait on a loaded machine
STREAMED = re.compile(r'natnet_frames=(\d+) dropped=(\d+) skipped=(\d+)')
FAILSAFES = re.compile(r'failsafes=(\d+)')
PUBLISHED = re.compile(r'mocap_bridge: published (\d+) messages')
GAIT_START = re.compile(r'\[(\d+\.\d+)\] \[[\w.]*gait_generator\]: started ')  # ROS time


def wait_for_line(path: Path, text: str, proc: subprocess.Popen) -> str:
    """The first line of the log at `path` holding `text`, once it is there."""
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        if path.exists():
            for line in path.read_text().splitlines():
                if text in line:
                    return line
        if proc.poll() is not None:
            sys.exit(f'the session ended before {path.name} said {text!r}')
        time.sleep(0.1)
    sys.exit(f'{path.name} never said {text!r}')


def summary(values_ms: np.ndarray) -> dict[str, float]:
    return {
        'p50': round(float(np.percentile(values_ms, 50)), 3),
        'p99': round(float(np.percentile(values_ms, 99)), 3),
        'max': round(float(values_ms.max()), 3),
    }


def truth_frames(run_dir: Path) -> set[int]:
    """The frame numbers the simulated Motive sent (truth.csv: one row per frame)."""
    with open(run_dir / 'truth.csv') as f:
        return {int(row['frame']) for row in csv.DictReader(f)}


def wire_times(run_dir: Path) -> np.ndarray:
    """When the simulated receiver got each frame [s, monotonic clock]."""
    with open(run_dir / 'wire.csv') as f:
        return np.array([float(row[0]) for row in list(csv.reader(f))[1:] if row])


def recording(run_dir: Path) -> tuple[list[int], np.ndarray, int | None]:
    """The recorded states' frame numbers, the servo frames' stamps [s, ROS time] and the
    servo driver's last missed deadlines."""
    numbers, stamps, missed = [], [], None
    with open(run_dir / 'session.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
            topics=['/swimmer/state', '/swimmer/servo_frames', '/diagnostics']
        ):
            if channel.topic == '/swimmer/state':
                numbers.append(msg.frame_number)
                continue
            if channel.topic == '/swimmer/servo_frames':
                stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                continue
            for status in msg.status:
                if status.name.endswith('MULTI link'):
                    values = {kv.key: kv.value for kv in status.values}
                    missed = int(values.get('missed_deadlines', -1))
    return numbers, np.array(stamps), missed


def run_session(seconds: float, loaded: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / 'run'
        proc = subprocess.Popen(
            [
                sys.executable,
                '-m',
                'swimmer_bringup.session',
                str(SESSION),
                '--duration',
                str(seconds + 2 * SETTLE + 2),
                '--run-dir',
                str(run_dir),
                '--set',
                'gait.cycles=0',
                *VIEW,
                '--quiet',
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        hogs: list[subprocess.Popen] = []
        client = None
        try:
            logs = run_dir / 'logs'
            serving = wait_for_line(logs / 'foxglove_bridge.log', 'serving ws://', proc)
            client = WatchingClient(serving.split()[-1], lambda topic: True).start()
            wait_for_line(logs / 'gait_generator.log', ']: started ', proc)
            window_start = time.monotonic() + SETTLE
            if loaded:
                hogs = [subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(2)]
            code = proc.wait(timeout=seconds + START_TIMEOUT)
        finally:
            for hog in hogs:
                hog.kill()
                hog.wait()
            if proc.poll() is None:
                proc.kill()
            watched = 0
            if client is not None:
                watched = sum(len(items) for items in client.received.values())
                client.stop()
        log = {p.stem: p.read_text() for p in (run_dir / 'logs').glob('*.log')}
        times = wire_times(run_dir)
        numbers, stamps, missed = recording(run_dir)
        sent = truth_frames(run_dir)
    window = times[(times >= window_start) & (times <= times[-1] - TAIL)]
    periods = np.diff(window)
    gait_start = float(GAIT_START.search(log['gait_generator']).group(1))
    written = stamps[(stamps >= gait_start + SETTLE) & (stamps <= stamps[-1] - TAIL)]
    streamed = STREAMED.search(log['sim_hardware'])
    published = PUBLISHED.search(log.get('mocap_bridge', ''))
    thread = [line for line in log.get('servo_driver', '').splitlines() if 'frame thread:' in line]
    return {
        'session_exit_code': code,
        'load_average_1min': round(os.getloadavg()[0], 2),
        'window_s': round(float(window[-1] - window[0]), 2),
        'frames_in_window': len(window),
        'wire_frame_period_ms': summary(periods * 1e3),
        'frame_periods_over_13ms': int(np.count_nonzero(periods > PERIOD_TARGET_MS * 1e-3)),
        'driver_write_period_ms': summary(np.diff(written) * 1e3),
        'failsafes': {
            'receiver_counter_whole_run': int(FAILSAFES.search(log['sim_hardware']).group(1)),
            'wire_gaps_in_window': int(np.count_nonzero(periods >= FAILSAFE_TIMEOUT)),
        },
        'mocap': {
            'motive_frames_sent': int(streamed.group(1)),
            'motive_frames_skipped': int(streamed.group(3)),
            'states_published': int(published.group(1)) if published else None,
            'states_recorded': len(numbers),
            'sent_frames_missing_in_recording': len(
                {f for f in sent if numbers[0] <= f <= numbers[-1]} - set(numbers)
            ),
        },
        'servo_driver': {
            'frame_thread': thread[0].split('frame thread: ')[-1] if thread else None,
            'missed_deadlines': missed,
        },
        'foxglove_client_messages': watched,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='steady window per run')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    result = {
        'idle': run_session(args.seconds, loaded=False),
        'beside_two_cpu_bound_processes': run_session(args.seconds, loaded=True),
    }
    for entry in result.values():
        period, fails = entry['wire_frame_period_ms'], entry['failsafes']
        entry['targets'] = {
            'failsafes_0': fails['wire_gaps_in_window'] == 0,
            'frame_period_p99_under_13ms': period['p99'] < PERIOD_TARGET_MS,
            'every_frame_recorded': entry['mocap']['sent_frames_missing_in_recording'] == 0,
        }
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
