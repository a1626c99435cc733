"""Benchmark: the CPU share of a whole simulated session, per process.

    ros_ws/swimmer exec python tests/bench/bench_session.py [--seconds 20]

Runs the simulated 3-link session (session runner, simulated hardware, gait generator,
servo driver, mocap bridge, model, recorder) for a fixed time and samples every process of
the session's tree with psutil. Prints JSON: CPU seconds and share of one core per process
over the steady part of the run (start-up excluded), the total as a share of the machine's
cores, and the recording's size and message rate. --foxglove: the live bridge on, with a
WebSocket client watching every topic (its share is the `foxglove_bridge` entry).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' Foxglove client
from foxglove_ws_client import WatchingClient  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
INSTALL = ROOT / 'ros_ws' / 'install'
SESSION = (
    INSTALL
    / 'swimmer_bringup'
    / 'share'
    / 'swimmer_bringup'
    / 'config'
    / ('session_sim_3link.yaml')
)
VIEW = ('--set', 'foxglove.enabled=true', '--set', 'foxglove.port=0')
STARTUP = 8.0  # s allowed for every node to come up before the steady window starts


def cpu_by_name(root: psutil.Process) -> dict[str, float]:
    """User+system CPU seconds of each process of the tree, by executable name."""
    usage: dict[str, float] = {}
    for proc in [root, *root.children(recursive=True)]:
        try:
            # A console script runs as `python SCRIPT ...`: name it by the script.
            command = proc.cmdline()
            name = Path(
                command[1] if Path(command[0]).name.startswith('python') else command[0]
            ).name
            times = proc.cpu_times()
        except (psutil.NoSuchProcess, psutil.AccessDenied, IndexError):
            continue
        usage[name] = usage.get(name, 0.0) + times.user + times.system
    return usage


def watch_everything(proc: subprocess.Popen) -> WatchingClient:
    """A client of the session's live bridge, subscribed to every topic it advertises."""
    for line in proc.stdout:
        if 'foxglove_bridge: serving ws://' in line:
            client = WatchingClient(line.split()[-1], lambda topic: True).start()
            # The rest of the runner's output, read so that it never blocks on a full pipe.
            threading.Thread(target=proc.stdout.read, daemon=True).start()
            return client
    sys.exit('the session announced no live bridge')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='steady window length')
    parser.add_argument('--foxglove', action='store_true', help='the live bridge on, watched')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / 'run'
        exe = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'
        proc = subprocess.Popen(
            [
                str(exe),
                str(SESSION),
                '--duration',
                str(STARTUP + args.seconds + 2),
                '--run-dir',
                str(run_dir),
                '--set',
                'gait.cycles=0',
                *(VIEW if args.foxglove else ()),
                '--quiet',
            ],
            stdout=subprocess.PIPE if args.foxglove else subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        root = psutil.Process(proc.pid)
        client = watch_everything(proc) if args.foxglove else None
        time.sleep(STARTUP)
        before, started = cpu_by_name(root), time.monotonic()
        time.sleep(args.seconds)
        after, elapsed = cpu_by_name(root), time.monotonic() - started
        watched = 0
        if client is not None:
            watched = sum(len(items) for items in client.received.values())
            client.stop()
        code = proc.wait(timeout=120)
        size = (run_dir / 'session.mcap').stat().st_size if code == 0 else 0
    share = {
        name: round((after[name] - before.get(name, 0.0)) / elapsed, 4) for name in sorted(after)
    }
    total = sum(share.values())
    print(
        json.dumps(
            {
                'session_exit_code': code,
                'window_s': round(elapsed, 2),
                'cpu_share_of_one_core': share,
                'total_share_of_one_core': round(total, 4),
                'total_share_of_machine': round(total / psutil.cpu_count(), 4),
                'cores': psutil.cpu_count(),
                'recording_mb': round(size / 1e6, 2),
                'foxglove_client_messages': watched,
            },
            indent=2,
        )
    )
    sys.exit(0 if code == 0 else 1)


if __name__ == '__main__':
    main()
