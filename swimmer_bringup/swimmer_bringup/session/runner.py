"""The session runner: one pool session from its description, each node its own process.

    session FILE [--duration S] [--cycles N] [--set key.sub=value ...] [--runs DIR] [--check]
                 [--preflight]

Starts the simulated hardware when the session's hardware is `sim`, runs the preflight
checks when asked (--preflight or session.preflight.run_first: a failed check stops the
session before any node, the results go into the recording's metadata), then every node from
its installed executable with a generated parameter file; prefixes and collects their logs
under the run directory; stops the whole session cleanly on Ctrl-C, at the end of the
duration or gait, or when a node dies (gait first, then the driver so it sends neutral
frames, then the rest, escalating SIGINT -> SIGTERM -> SIGKILL); exits non-zero naming
the node that failed. Needs no rclpy: it supervises processes.
"""

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO

import yaml

from swimmer_bringup.bringup.rig_io import rig_endpoints
from swimmer_bringup.preflight import preflight, write_results
from swimmer_bringup.session.description import (
    STOP_ORDER,
    Endpoints,
    NodeSpec,
    Session,
    load,
    prepare,
)

SIM_EXECUTABLE = ('swimmer_driver', 'sim_hardware')
SIM_READY_TIMEOUT = 30.0  # s for the simulated hardware to report its endpoints
NODE_READY_TIMEOUT = 30.0  # s for a node to be constructed (imports on a loaded machine)
READY = 'ready'  # what swimmer_model.ros.node_main prints once a node is constructed
STOP_GRACE = (8.0, 4.0)  # s after SIGINT, then after SIGTERM, before SIGKILL
GAIT_END_MARGIN = 2.0  # s after the gait's ramp-out before the session stops
POLL_PERIOD = 0.1  # s between liveness checks


class SessionFailure(RuntimeError):
    """The session could not run or a process failed; the message names what."""


def find_executable(package: str, executable: str) -> Path:
    """Where `ros2 run package executable` would look: <prefix>/lib/<package>/<executable>."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix) / 'lib' / package / executable
        if prefix and candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise SessionFailure(
        f'{package}/{executable} is not installed (is the workspace built and its setup sourced?)'
    )


@dataclass
class Managed:
    """A supervised child process and the thread that prefixes and logs its output."""

    name: str
    proc: subprocess.Popen
    log: IO[str]
    echo: bool
    lines: list[str] = field(default_factory=list)
    thread: threading.Thread | None = None

    def start_pump(self) -> None:
        self.thread = threading.Thread(target=self._pump, daemon=True)
        self.thread.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()
            self.lines.append(line)
            if self.echo:
                sys.stdout.write(f'[{self.name}] {line}')
                sys.stdout.flush()

    def close(self) -> None:
        """After the process ended: the rest of its output, then the log file."""
        if self.thread is not None:
            self.thread.join(timeout=STOP_GRACE[1])
        self.log.close()


class SessionRunner:
    """Runs one session; `run()` returns the exit code."""

    def __init__(
        self,
        session: Session,
        run_dir: Path,
        duration: float | None,
        echo: bool = True,
        preflight: bool = False,
    ) -> None:
        self.session = session
        self.run_dir = run_dir
        self.duration = duration
        self.echo = echo
        self.preflight = preflight or session.preflight.run_first
        self.children: dict[str, Managed] = {}
        self.stop_requested = threading.Event()

    def run(self) -> int:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / 'logs').mkdir(exist_ok=True)
        # Everyone (simulated hardware, recorder metadata) reads the description as run.
        self.session = load(self._write_effective_session())
        print(f'session: {self.session.name}, run directory {self.run_dir}', flush=True)
        failure = None
        try:
            endpoints = self._start_hardware()
            recording = self.run_dir / 'session.mcap'
            checks = self._run_preflight(endpoints) if self.preflight else None
            for spec in self.session.node_specs(endpoints, recording, checks):
                self._start_node(spec)
            failure = self._supervise()
        except SessionFailure as error:
            failure = str(error)
        finally:
            stop_failures = self._stop_all()
        if failure or stop_failures:
            print(
                f'session: FAILED: {failure or "; ".join(stop_failures)}',
                file=sys.stderr,
                flush=True,
            )
            return 1
        print(f'session: done, run directory {self.run_dir}', flush=True)
        return 0

    def _write_effective_session(self) -> Path:
        """The description as run (overrides applied, defaults filled in, absolute config
        paths); its path."""
        path = self.run_dir / 'session.yaml'
        path.write_text(self.session.effective_yaml())
        return path

    def _spawn(self, name: str, command: list[str]) -> Managed:
        log = open(self.run_dir / 'logs' / f'{name}.log', 'w')  # noqa: SIM115 closed in _stop_all
        proc = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        managed = Managed(name, proc, log, self.echo)
        self.children[name] = managed
        managed.start_pump()
        return managed

    def _start_hardware(self) -> Endpoints:
        if not self.session.simulated:
            return self.session.real_endpoints()
        exe = find_executable(*SIM_EXECUTABLE)
        sim = self._spawn(
            'sim_hardware',
            [
                str(exe),
                '--session',
                str(self.session.path),
                '--truth',
                str(self.run_dir / 'truth.csv'),
            ],
        )
        self._wait_for(sim, 'READY', SIM_READY_TIMEOUT)
        announced = (line.split() for line in sim.lines if line.strip())
        values = {word: rest for word, *rest in announced}
        try:
            host, command_port = values['NATNET'][0], int(values['NATNET'][1])
            return Endpoints(
                serial_port=values['SERIAL'][0],
                natnet_server=host,
                natnet_command_port=command_port,
                natnet_local=host,
            )
        except (KeyError, IndexError, ValueError):
            raise SessionFailure(f'sim_hardware announced no endpoints: {values}') from None

    def _run_preflight(self, endpoints: Endpoints) -> Path:
        """The preflight against the started hardware; its results file. SessionFailure
        naming the first failed check."""
        sim = self.session.simulated
        rig = rig_endpoints(
            self.session, endpoints.serial_port if sim else '', endpoints.natnet_command_port
        )
        results = preflight(self.session.path, (), rig, lambda line: print(f'[preflight] {line}'))
        path = self.run_dir / 'preflight.yaml'
        write_results(path, results)
        failed = [r for r in results if r.ok is False]
        if failed:
            raise SessionFailure(f'preflight: {failed[0].name}: {failed[0].line}')
        return path

    def _start_node(self, spec: NodeSpec) -> None:
        params = self.run_dir / 'params' / f'{spec.name}.yaml'
        params.parent.mkdir(exist_ok=True)
        params.write_text(yaml.safe_dump({spec.name: {'ros__parameters': spec.parameters}}))
        exe = find_executable(spec.package, spec.executable)
        node = self._spawn(
            spec.name,
            [str(exe), '--ros-args', '-r', f'__node:={spec.name}', '--params-file', str(params)],
        )
        # In start order, each node is up (subscribed) before the next one publishes.
        self._wait_for(node, f'{spec.name}: {READY}', NODE_READY_TIMEOUT)

    def _wait_for(self, child: Managed, line: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not any(text.startswith(line) for text in child.lines):
            if child.proc.poll() is not None:
                raise SessionFailure(
                    f'{child.name} exited with code {child.proc.returncode} '
                    'while starting: ' + ''.join(child.lines[-5:]).strip()
                )
            if time.monotonic() > deadline:
                raise SessionFailure(f'{child.name} not ready within {timeout} s')
            if self.stop_requested.is_set():
                raise SessionFailure(f'stopped while {child.name} was starting')
            time.sleep(POLL_PERIOD / 10)

    def _supervise(self) -> str | None:
        """Wait for the end, Ctrl-C or a death; return why it failed, or None."""
        duration = self.duration
        if duration is None and self.session.gait_duration() is not None:
            duration = self.session.gait_duration() + GAIT_END_MARGIN
        end = None if duration is None else time.monotonic() + duration
        while not self.stop_requested.is_set():
            for child in self.children.values():
                code = child.proc.poll()
                if code is not None:
                    tail = ''.join(child.lines[-3:]).strip()
                    return f'{child.name} exited with code {code}' + (f': {tail}' if tail else '')
            if end is not None and time.monotonic() >= end:
                return None
            self.stop_requested.wait(POLL_PERIOD)
        return None

    def _stop_all(self) -> list[str]:
        """Stop in STOP_ORDER (then the simulated hardware); return the unclean stops."""
        order = [n for n in STOP_ORDER if n in self.children] + [
            n for n in self.children if n not in STOP_ORDER
        ]
        failures = []
        for name in order:
            child = self.children[name]
            code = _stop(child.proc)
            if code not in (0, -signal.SIGINT, None):
                failures.append(f'{name} stopped with code {code}')
            child.close()
        return failures


def _stop(proc: subprocess.Popen) -> int | None:
    """SIGINT, then SIGTERM, then SIGKILL, each after its grace period; return the exit code."""
    if proc.poll() is not None:
        return proc.returncode
    for sig, grace in ((signal.SIGINT, STOP_GRACE[0]), (signal.SIGTERM, STOP_GRACE[1])):
        proc.send_signal(sig)
        try:
            return proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            continue
    proc.kill()
    proc.wait()
    return proc.returncode


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='session',
        description=__doc__.split('\n\n')[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('file', type=Path, help='session description (YAML)')
    parser.add_argument('--duration', type=float, help='stop after this many seconds')
    parser.add_argument('--cycles', type=int, help='run the gait for this many cycles, then stop')
    parser.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='KEY=VALUE',
        help='override a key of the description, e.g. gait.amplitude=0.5',
    )
    parser.add_argument(
        '--runs', type=Path, help='parent of the run directory (default: recording.directory)'
    )
    parser.add_argument('--run-dir', type=Path, help='exact run directory to use')
    parser.add_argument('--quiet', action='store_true', help='only log to the run directory')
    parser.add_argument(
        '--check',
        action='store_true',
        help='check the description, its files and the overrides, print the effective '
        'description and start nothing (exit 2 on a configuration error)',
    )
    parser.add_argument(
        '--preflight', action='store_true', help='run the preflight checks before any node'
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    overrides = list(args.set)
    if args.cycles is not None:
        if args.cycles < 1:
            print('session: --cycles must be at least 1', file=sys.stderr)
            return 2
        overrides.append(f'gait.cycles={args.cycles}')
    option = '--run-dir' if args.run_dir else '--runs'
    session = prepare(args.file, overrides, args.run_dir or args.runs, option, args.check)
    if isinstance(session, int):
        return session
    stamp = datetime.now().strftime('%Y%m%d-%H%M%S')
    runs = args.runs or Path(session.config.recording.directory)
    run_dir = args.run_dir or runs / f'{session.name}-{stamp}'
    runner = SessionRunner(
        session, run_dir.resolve(), args.duration, echo=not args.quiet, preflight=args.preflight
    )
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: runner.stop_requested.set())
    try:
        return runner.run()
    except SessionFailure as error:
        print(f'session: {error}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
