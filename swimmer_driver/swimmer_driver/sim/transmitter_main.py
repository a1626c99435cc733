"""Run the simulated transmitter and servos as a process.

    python -m swimmer_driver.sim.transmitter_main --calibration FILE [--tcp PORT] [--log CSV]

Prints `PORT <path or socket:// URL>` as its first line of stdout, serves until SIGINT or
SIGTERM, then prints its counters to stderr and exits 0. Exit status 2: bad arguments or
calibration; 1: the --log file was refused by the disk (said in one line; the servos go on).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.multi import DEFAULT_DSM_SUB_PROTOCOL, parse_dsm_sub_protocol
from swimmer_driver.sim.servos import DEFAULT_TIME_CONSTANT, ServoParams
from swimmer_driver.sim.transmitter import FailsafeMode, SimTransmitter
from swimmer_model.config.schema import ConfigError
from swimmer_model.ros.stop_signals import on_stop_signal

EXIT_USAGE = 2
_WAKE_INTERVAL = 0.5  # [s] the main thread re-checks for a stop request this often


def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--calibration', required=True, type=Path, help='servo calibration YAML')
    parser.add_argument(
        '--tcp',
        type=int,
        metavar='PORT',
        help='listen on 127.0.0.1:PORT (0: any free port) instead of a pty',
    )
    parser.add_argument('--log', type=Path, metavar='CSV', help='servo angle history CSV')
    parser.add_argument(
        '--link',
        type=Path,
        metavar='PATH',
        help='also make PATH a symlink to the pty, a port name that survives '
        'restarts of this process',
    )
    parser.add_argument(
        '--failsafe',
        choices=[m.value for m in FailsafeMode],
        default=FailsafeMode.NEUTRAL.value,
        help='servo behaviour without frames',
    )
    parser.add_argument(
        '--time-constant',
        type=float,
        default=DEFAULT_TIME_CONSTANT,
        metavar='S',
        help='servo lag time constant [s]',
    )
    parser.add_argument(
        '--sub-protocol',
        default=DEFAULT_DSM_SUB_PROTOCOL.name,
        help='DSM sub-protocol the receiver is bound with (e.g. DSMX_2F)',
    )
    args = parser.parse_args(argv)
    if args.tcp is not None and args.link is not None:
        parser.error('--link names a pty; it does not apply with --tcp')
    try:
        args.sub_protocol = parse_dsm_sub_protocol(
            int(args.sub_protocol) if args.sub_protocol.isdigit() else args.sub_protocol
        )
        args.servo_params = ServoParams(time_constant=args.time_constant)
    except ValueError as exc:
        parser.error(str(exc))
    return args


def _replace_symlink(link: Path, target: str) -> None:
    temporary = link.with_name(f'.{link.name}.{os.getpid()}')
    temporary.unlink(missing_ok=True)
    temporary.symlink_to(target)
    temporary.replace(link)  # atomic: a reconnecting driver never sees the name missing


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse_args(argv)
    try:
        calibration = load_calibration(args.calibration)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    stop = threading.Event()
    on_stop_signal(lambda _sig: stop.set())
    refused: list[str] = []  # the --log file the disk refused: said once, exit 1 at the end

    def history_refused(path: Path, error: OSError) -> None:
        refused.append(f'{path}: {error.strerror or error}')
        print(f'transmitter: cannot write {refused[0]}; its rows stop there', file=sys.stderr)

    transmitter = SimTransmitter(
        calibration,
        tcp_port=args.tcp,
        failsafe=FailsafeMode(args.failsafe),
        servo_params=args.servo_params,
        sub_protocol=args.sub_protocol,
        history_csv=args.log,
        on_history_error=history_refused,
    )
    port = transmitter.start()
    try:
        if args.link is not None:
            _replace_symlink(args.link, port)
        print(f'PORT {port}', flush=True)
        while not stop.wait(_WAKE_INTERVAL):
            pass
    finally:
        transmitter.stop()
        if args.link is not None and args.link.is_symlink() and os.readlink(args.link) == port:
            args.link.unlink()
    receiver = transmitter.receiver
    print(
        f'frames={receiver.counters.frames} ignored={receiver.counters.ignored} '
        f'failsafes={receiver.counters.failsafes} '
        f'rejected={sum(receiver.decoder.rejected.values())} '
        f'skipped_bytes={receiver.decoder.skipped_bytes}',
        file=sys.stderr,
    )
    return 1 if refused else 0


if __name__ == '__main__':
    sys.exit(main())
