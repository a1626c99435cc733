"""sim_hardware: the simulated pool lab (RF module, servos, pool, Motive) as one process.

    sim_hardware --config FILE [--truth CSV] [--wire CSV] [--gait-standalone]

FILE is its own resolved configuration (`sim_hardware:`, sim/schema.py SimHardwareFile: the
robot, servo and mocap files, the pool settings and the rig, the gait, the ports), written by
whoever starts it (the session runner, from the session description). Prints, one per line
and flushed: `SERIAL <url>` (the pty's path, or socket://127.0.0.1:PORT), `NATNET 127.0.0.1
<command port>`, then `READY`. Runs until SIGINT, SIGTERM or SIGHUP; then it keeps receiving
until the driver's frames have stopped for QUIET_TIME (at most QUIET_LIMIT), so a driver
stopped at the same moment still lands its neutral frames, prints its counters on stderr and
exits 0. Exit status 2: bad arguments or configuration; 1: a failure while running,
a file the disk refused included (said in one line; the frames go on, its rows stop).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from swimmer_driver.sim.configuration import load_sim_setup
from swimmer_driver.sim.hardware import SimHardware
from swimmer_model.config.schema import ConfigError
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.stop_signals import on_stop_signal

EXIT_FAILURE = 1
EXIT_USAGE = 2
WAKE_INTERVAL = 0.5  # [s] the main thread re-checks for a stop request this often
QUIET_TIME = 0.15  # [s] without a servo frame: the driver has let go of the port
QUIET_LIMIT = 2.0  # [s] longest wait for that after a stop request


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='sim_hardware',
        description=__doc__.split('\n\n')[0],
        epilog="The settings' keys (swimmer_driver doc/pool.md): preset (perfect or lab), "
        'pool_delta, natnet_version, mocap_rate, marker_noise, occlusion_rate, '
        'occlusion_duration, drop_rate, flip_rate, flip_duration, latency_jitter, current, '
        'start_pose, seed, step, the effects drag, immersion, walls, servos, and rig (the real '
        'wiring, servos, receiver and Motive: sim/rig.py).',
    )
    parser.add_argument(
        '--config', required=True, type=Path, help='its resolved configuration YAML'
    )
    parser.add_argument('--truth', type=Path, metavar='CSV', help='write the ground truth here')
    parser.add_argument(
        '--wire', type=Path, metavar='CSV', help='write every servo frame received, decoded'
    )
    parser.add_argument(
        '--gait-standalone',
        action='store_true',
        help="drive the servos from the configuration's gait instead of MULTI frames",
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    stop = threading.Event()
    on_stop_signal(lambda _sig: stop.set())
    try:
        hardware = SimHardware(
            load_sim_setup(args.config),
            truth_csv=args.truth,
            wire_csv=args.wire,
            gait_standalone=args.gait_standalone,
        )
    except ConfigError as error:  # one line per problem, naming file and key
        print(error, file=sys.stderr)
        return EXIT_USAGE
    except ValueError as error:  # a component refusing a setting
        print(f'sim_hardware: {error}', file=sys.stderr)
        return EXIT_USAGE
    try:
        endpoints = hardware.start()
    except OSError as error:
        print(f'sim_hardware: cannot open the simulated hardware: {error}', file=sys.stderr)
        return EXIT_FAILURE
    try:
        print(f'SERIAL {endpoints.serial_port}', flush=True)
        print(f'NATNET {endpoints.natnet_address} {endpoints.natnet_command_port}', flush=True)
        print('READY', flush=True)
        while not stop.wait(WAKE_INTERVAL):
            pass
        _wait_for_quiet_wire(hardware)
    finally:
        stopped = _stop(hardware)
    return 0 if stopped and hardware.write_error is None else EXIT_FAILURE


def _wait_for_quiet_wire(hardware: SimHardware) -> None:
    """Until no servo frame arrived for QUIET_TIME, or QUIET_LIMIT passed."""
    receiver = hardware.transmitter.receiver
    deadline = time.monotonic() + QUIET_LIMIT
    while time.monotonic() < deadline:
        last = receiver.last_frame_time
        if last is None or time.monotonic() - last >= QUIET_TIME:
            return
        time.sleep(QUIET_TIME / 5)


def _stop(hardware: SimHardware) -> bool:
    """Stop the hardware and report on stderr; False if a component failed."""
    try:
        hardware.stop()
    except Exception as error:
        _report(f'sim_hardware: stopped with a failure: {error!r}')
        return False
    _report(f'sim_hardware: {hardware.counters()}')
    return True


def _report(line: str) -> None:
    with contextlib.suppress(BrokenPipeError):  # the supervisor died: nobody reads it
        print(line, file=sys.stderr, flush=True)


def entry() -> None:
    """The executable: main(), then exit_now (everything is closed by then)."""
    exit_now(main())


if __name__ == '__main__':
    entry()
