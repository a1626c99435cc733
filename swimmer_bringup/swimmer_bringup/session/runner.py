"""The session runner: one pool session from its description, each node its own process.

    session FILE [--duration S] [--cycles N] [--set key.sub=value ...] [--runs DIR] [--check]
                 [--preflight]

A session is a sealed unit. It runs in a ROS graph of its own (a simulated session takes a
free ROS_DOMAIN_ID by itself, a real one takes session.ros.domain_id or ROS_DOMAIN_ID) with
every node under the robot's namespace, and only the session commands its robot: the runner
makes a command key for each run (command.key in the run folder, owner-only), its gait
generator and steering sign their setpoints and modulations with it, and its driver and gait
generator take nothing else (the run id is in the gait ids too). The runner checks the run
folder before anything moves, starts the simulated hardware when the session's hardware is
`sim`, then every node from its installed executable with a generated parameter file, and
collects their logs under the run folder.
With --preflight or session.preflight.run_first it runs the preflight checks
(swimmer_bringup.preflight, a process of its own) against the session's own hardware before
any node starts: a failed check stops the session, and the results (preflight.yaml in the
run folder, its output in preflight.log) go into the recording's metadata.

It stops the whole session in order on SIGINT, SIGTERM or SIGHUP, at the end of the duration
or of the gait (counted from the gait's actual start), when a node dies, or when the run
folder fails: gait first, then the driver so it sends its neutral frames, then the rest, the
recorder last so the recording holds those frames (escalating SIGINT -> SIGTERM -> SIGKILL).
If the runner itself dies, even by SIGKILL, every child gets SIGTERM from the kernel
(PR_SET_PDEATHSIG) and stops the same way. A recording left by a recorder that died is
repaired (swimmer_bringup.recover). Exits 0 ("done") only when nothing was lost, else 1 with
one line naming what failed. Needs no rclpy: it supervises processes.
"""

import argparse
import contextlib
import ctypes
import os
import secrets
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import yaml

from swimmer_bringup.session.description import (
    COMMAND_KEY_FILE,
    SIM_FILE,
    STOP_ORDER,
    Endpoints,
    NodeSpec,
    Session,
    prepare,
)
from swimmer_bringup.session.loopback_dds import loopback_environment
from swimmer_bringup.session.preflight_results import first_failure, read_results
from swimmer_bringup.session.ros_domain import DomainLease, DomainUnavailable, take_free_domain
from swimmer_bringup.session.run_folder import (
    RunFolderTaken,
    claim_run_folder,
    run_folder_name,
)
from swimmer_driver.sim.configuration import write_sim_config
from swimmer_model.recording.reader import RecordingError
from swimmer_model.recording.recover import recover
from swimmer_model.ros import names
from swimmer_model.ros.stop_signals import on_stop_signal
from swimmer_model.supervisor_lines import (
    DROPPED,
    GAIT_ENDED,
    GAIT_STARTED,
    RECORDING,
    error_of,
    ready_line,
    serving_line,
    status_of,
    statuses,
)
from swimmer_model.trust.command_key import CommandKeyError, create_key

SIM_EXECUTABLE = ('swimmer_driver', 'sim_hardware')
SIM_READY_TIMEOUT = 30.0  # s for the simulated hardware to report its endpoints
NODE_READY_TIMEOUT = 30.0  # s for a node to be constructed (imports on a loaded machine)
STOP_GRACE = (8.0, 4.0)  # s after SIGINT, then after SIGTERM, before SIGKILL
GAIT_END_MARGIN = 2.0  # s after the gait's ramp-out before the session stops
POLL_PERIOD = 0.1  # s between liveness checks
MIN_FREE_BYTES = 200 * 2**20  # a run folder with less free space is refused before the start
# Recorded from their first message on: the gait starts only once the recorder has them.
RECORDED_BEFORE_GAIT = (names.SERVO_FRAMES, names.STATE)
DELIVERY_TIME = 0.05  # s for the driver's last published frames to reach the recorder
PR_SET_PDEATHSIG = 1  # linux/prctl.h
RESOLVED_FILE = 'session.resolved.yaml'  # the description as run, in the run directory
PREFLIGHT = (sys.executable, '-m', 'swimmer_bringup.preflight')  # the tool, as a process
PREFLIGHT_FILES = ('preflight.yaml', 'preflight.log')  # its results and output, in the run dir


class SessionFailure(RuntimeError):
    """The session could not run or a process failed; the message names what."""


def say(text: str, error: bool = False) -> None:
    """One line to the terminal, if there still is one (SIGHUP: it may be gone)."""
    with contextlib.suppress(OSError):
        print(text, file=sys.stderr if error else sys.stdout, flush=True)


def find_executable(package: str, executable: str) -> Path:
    """Where `ros2 run package executable` would look: <prefix>/lib/<package>/<executable>."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix) / 'lib' / package / executable
        if prefix and candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise SessionFailure(
        f'{package}/{executable} is not installed (is the workspace built and its setup sourced?)'
    )


def die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the runner dies, however it dies."""
    parent = os.getppid()
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent:  # the runner died before the prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


def open_run_folder(run_dir: Path, run_id: str) -> None:
    """Claim the run folder for this run (session.run_folder); refuse one that is another
    run's or holds anything, cannot be created or written, or is nearly full."""
    try:
        claim_run_folder(run_dir, run_id)
        (run_dir / 'logs').mkdir()
        probe = run_dir / '.write_probe'
        probe.write_bytes(b'\0' * 4096)
        probe.unlink()
        free = shutil.disk_usage(run_dir).free
    except RunFolderTaken as error:
        raise SessionFailure(str(error)) from None
    except OSError as error:
        raise SessionFailure(f'{error.filename or run_dir}: {error.strerror or error}') from None
    if free < MIN_FREE_BYTES:
        raise SessionFailure(
            f'{run_dir}: only {free / 2**20:.0f} MB free, a session needs '
            f'{MIN_FREE_BYTES / 2**20:.0f} MB'
        )


@dataclass
class Managed:
    """A supervised child process and the thread that prefixes and logs its output.

    A log write that fails (disk full) is kept in `log_error`; the output is still read, so
    the child never blocks on a full pipe."""

    name: str
    proc: subprocess.Popen
    log: IO[str]
    echo: bool
    on_log_error: threading.Event
    lines: list[str] = field(default_factory=list)
    thread: threading.Thread | None = None
    log_error: str | None = None
    events: dict[str, float] = field(default_factory=dict)  # status event -> first [monotonic s]

    def start_pump(self) -> None:
        self.thread = threading.Thread(target=self._pump, daemon=True)
        self.thread.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)
            status = status_of(self.name, line)
            if status is not None:  # when the process said it (supervisor_lines' status lines)
                self.events.setdefault(status[0], time.monotonic())
            if self.log_error is None:
                try:
                    self.log.write(line)
                    self.log.flush()
                except OSError as error:
                    self.log_error = f'{self.log.name}: {error.strerror or error}'
                    self.on_log_error.set()
            if self.echo:
                try:
                    sys.stdout.write(f'[{self.name}] {line}')
                    sys.stdout.flush()
                except OSError:  # the terminal is gone (SIGHUP): the log still has it
                    self.echo = False

    def why(self) -> str:
        """One line on how it ended: its error line, else its last line of output."""
        code = self.proc.returncode
        reason = error_of(self.name, self.lines) or next(
            (line.strip() for line in reversed(self.lines) if line.strip()), ''
        )
        return f'{self.name} exited with code {code}' + (f': {reason}' if reason else '')

    def close(self) -> None:
        """After the process ended: the rest of its output, then the log file."""
        if self.thread is not None:
            self.thread.join(timeout=STOP_GRACE[1])
        try:
            self.log.close()
        except OSError as error:
            self.log_error = self.log_error or f'{self.log.name}: {error.strerror or error}'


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
        self.stop_signal: int | None = None
        self.run_id = f'{session.name}-{secrets.token_hex(3)}'
        self.domain: DomainLease | None = None
        self.env = dict(os.environ)

    def request_stop(self, signum: int) -> None:
        """From a signal handler: stop in order."""
        self.stop_signal = signum
        self.stop_requested.set()

    def run(self) -> int:
        failure = None
        try:
            open_run_folder(self.run_dir, self.run_id)
            self._take_domain()
            # Every process reads the description as run, resolved once (or its own part).
            self.session = self.session.at(self._write_resolved_session())
            self._child_environment()
            say(
                f'session: {self.session.name}, run {self.run_id}, '
                f'ROS_DOMAIN_ID={self.domain.domain_id}, namespace {self.session.namespace}, '
                f'run directory {self.run_dir}'
            )
            endpoints = self._start_hardware()
            recording = self.run_dir / 'session.mcap'
            checks = self._run_preflight(endpoints) if self.preflight else None
            key = self._command_key()
            for spec in self.session.node_specs(endpoints, recording, self.run_id, checks, key):
                if spec.name == 'gait_generator':
                    self._wait_for_recorder()
                self._start_node(spec)
            failure = self._supervise()
        except SessionFailure as error:
            failure = str(error)
        except OSError as error:  # the run folder failed under us
            failure = f'{error.filename or self.run_dir}: {error.strerror or error}'
        finally:
            problems = self._stop_all()
            if self.domain is not None:
                self.domain.release()
        problems = list(dict.fromkeys(([failure] if failure else []) + problems))  # each once
        if problems:
            say(f'session: FAILED: {"; ".join(problems)}', error=True)
            return 1
        how = f' (stopped by {signal.Signals(self.stop_signal).name})' if self.stop_signal else ''
        say(f'session: done{how}, run directory {self.run_dir}')
        return 0

    def _command_key(self) -> Path:
        """A new command key for this run, readable by its owner only: the nodes that read
        it sign their setpoints and modulations, the driver and the gait generator take only
        those (swimmer_model.trust), so nobody else on the domain can command the robot."""
        path = self.run_dir / COMMAND_KEY_FILE
        try:
            return create_key(path)  # in a run folder of this run's own: never an old key
        except CommandKeyError as error:
            raise SessionFailure(str(error)) from None

    def _child_environment(self) -> None:
        """What the children run with on top of the runner's environment and the domain: a
        simulated session's DDS on the loopback interface only (session.loopback_dds)."""
        if self.session.simulated:
            self.env.update(loopback_environment(self.run_dir, self.env))

    def _take_domain(self) -> None:
        wanted = self.session.ros['domain_id']
        if wanted == 'auto' and not self.session.simulated:
            wanted = None  # a real session joins the lab's graph: ROS_DOMAIN_ID
        if wanted == 'auto':
            try:
                self.domain = take_free_domain()
            except DomainUnavailable as error:
                raise SessionFailure(str(error)) from None
        else:
            if wanted is None:
                env = os.environ.get('ROS_DOMAIN_ID', '')
                if not env.isdigit():
                    raise SessionFailure(
                        f'{self.session.path}: a real session needs session.ros.domain_id '
                        'or ROS_DOMAIN_ID in the environment'
                    )
                wanted = int(env)
            self.domain = DomainLease(wanted, None)
        self.env['ROS_DOMAIN_ID'] = str(self.domain.domain_id)

    def _write_resolved_session(self) -> Path:
        """The description as run (overrides applied, defaults filled in, absolute config
        paths); its path."""
        path = self.run_dir / RESOLVED_FILE
        path.write_text(self.session.effective_yaml())
        return path

    def _spawn(
        self, name: str, command: list[str], log_path: Path | None = None, echo: bool = False
    ) -> Managed:
        """Start a supervised child; its output to `log_path` (default logs/<name>.log) and
        to the terminal unless --quiet (always with `echo`)."""
        log_path = log_path or self.run_dir / 'logs' / f'{name}.log'
        log = open(log_path, 'w')  # noqa: SIM115 closed in _stop_all
        proc = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            bufsize=1,
            start_new_session=True,  # a terminal's Ctrl-C reaches the runner only
            preexec_fn=die_with_parent,
            env=self.env,
        )
        managed = Managed(name, proc, log, self.echo or echo, self.stop_requested)
        self.children[name] = managed
        managed.start_pump()
        return managed

    def _start_hardware(self) -> Endpoints:
        if not self.session.simulated:
            return self.session.real_endpoints()
        exe = find_executable(*SIM_EXECUTABLE)
        params = self.run_dir / 'params'
        params.mkdir(exist_ok=True)
        config = write_sim_config(self.session.sim_hardware(), params / SIM_FILE)
        sim = self._spawn(
            'sim_hardware',
            [
                str(exe),
                '--config',
                str(config),
                '--truth',
                str(self.run_dir / 'truth.csv'),
                '--wire',
                str(self.run_dir / 'wire.csv'),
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
        """The preflight, a supervised process like every other, against the started
        hardware (its lines always shown: they say what to do); its results file.
        SessionFailure naming the first failed check, or how the preflight ended."""
        results, log = (self.run_dir / name for name in PREFLIGHT_FILES)
        command = [*PREFLIGHT, str(self.session.path), '--output', str(results)]
        if self.session.simulated:
            port = str(endpoints.natnet_command_port)
            command += ['--serial', endpoints.serial_port, '--natnet-port', port]
        preflight = self._spawn('preflight', command, log, echo=True)
        while preflight.proc.poll() is None:
            if self.stop_requested.wait(POLL_PERIOD):
                raise SessionFailure(self._why_stopped() or 'stopped during the preflight')
        preflight.close()
        del self.children[preflight.name]  # over: not one of the session's processes
        if preflight.log_error:
            raise SessionFailure(preflight.log_error)
        failed = first_failure(read_results(results)) if results.exists() else None
        if failed is not None:
            raise SessionFailure(f'preflight: {failed.name}: {failed.line}')
        if preflight.proc.returncode != 0:
            raise SessionFailure(preflight.why())
        return results

    def _start_node(self, spec: NodeSpec) -> None:
        params = self.run_dir / 'params' / f'{spec.name}.yaml'
        params.parent.mkdir(exist_ok=True)
        full_name = f'{self.session.namespace.rstrip("/")}/{spec.name}'  # what rcl matches
        params.write_text(yaml.safe_dump({full_name: {'ros__parameters': spec.parameters}}))
        exe = find_executable(spec.package, spec.executable)
        node = self._spawn(
            spec.name,
            [
                str(exe),
                '--ros-args',
                '-r',
                f'__node:={spec.name}',
                '-r',
                f'__ns:={self.session.namespace}',
                '--params-file',
                str(params),
            ],
        )
        # In start order, each node is up (subscribed) before the next one publishes.
        self._wait_for(node, ready_line(spec.name), NODE_READY_TIMEOUT)
        for line in node.lines:  # where a node serves something (the live view's URL)
            if line.startswith(serving_line(spec.name, '')):
                print(f'session: {line.strip()}', flush=True)

    def _wait_for_recorder(self) -> None:
        """Until the recorder records the streams of the nodes started so far."""
        recorder = self.children.get('recorder')
        wanted = self.session.recording.get('topics') or []
        for name in RECORDED_BEFORE_GAIT:
            topic = names.resolve(name, self.session.namespace)
            if recorder is not None and (not wanted or topic in wanted):
                self._wait_for_status(recorder, RECORDING, topic, NODE_READY_TIMEOUT)

    def _wait_for(self, child: Managed, line: str, timeout: float) -> None:
        """Until `child` printed a line starting with `line`."""
        self._wait_until(child, lambda: any(text.startswith(line) for text in child.lines), timeout)

    def _wait_for_status(self, child: Managed, event: str, value: str, timeout: float) -> None:
        """Until `child` said the status event `event` with `value`."""
        self._wait_until(child, lambda: value in statuses(child.name, child.lines, event), timeout)

    def _wait_until(self, child: Managed, done: Callable[[], bool], timeout: float) -> None:
        """Until done() while `child` runs; SessionFailure when it dies, at the timeout, or
        on a stop."""
        deadline = time.monotonic() + timeout
        while not done():
            if child.proc.poll() is not None:
                child.close()
                raise SessionFailure(f'{child.why()} (while starting)')
            if time.monotonic() > deadline:
                raise SessionFailure(f'{child.name} not ready within {timeout} s')
            if self.stop_requested.is_set():
                raise SessionFailure(self._why_stopped() or f'stopped while {child.name} started')
            time.sleep(POLL_PERIOD / 10)

    def _why_stopped(self) -> str | None:
        """A failure that set stop_requested (a log write), or None for a signal."""
        errors = [c.log_error for c in self.children.values() if c.log_error]
        return errors[0] if errors else None

    def _gait_event(self, event: str) -> float | None:
        """When the gait generator said `event` (GAIT_STARTED, GAIT_ENDED), if it has."""
        gait = self.children.get('gait_generator')
        return None if gait is None else gait.events.get(event)

    def _supervise(self) -> str | None:
        """Wait for the end, a stop signal or a death; return why it failed, or None.

        The gait's duration counts from its actual start: it waits for its subscribers."""
        start = time.monotonic()
        gait_duration = self.session.gait_duration()
        while not self.stop_requested.is_set():
            for child in self.children.values():
                if child.proc.poll() is not None:
                    return child.why()
            now = time.monotonic()
            if self.duration is not None and now - start >= self.duration:
                return None
            gait_start = self._gait_event(GAIT_STARTED)
            has_gait = 'gait_generator' in self.children
            if has_gait and gait_start is None and now - start > NODE_READY_TIMEOUT:
                return f'the gait did not start within {NODE_READY_TIMEOUT} s of the nodes'
            if (
                self.duration is None
                and gait_duration is not None
                and gait_start is not None
                and now - gait_start >= gait_duration + GAIT_END_MARGIN
            ):
                return None
            ended = self._gait_event(GAIT_ENDED) if 'steering' in self.children else None
            if self.duration is None and ended is not None and now - ended >= GAIT_END_MARGIN:
                return None  # the steering reached its goal and stopped the gait
            self.stop_requested.wait(POLL_PERIOD)
        return self._why_stopped()

    def _stop_all(self) -> list[str]:
        """Stop the nodes before the recorder in STOP_ORDER at once; once the driver has
        sent (and published) its neutral frames and closed the port, the recorder and the
        simulated hardware; then escalate for any still running. Return what went wrong."""
        first = [n for n in STOP_ORDER[: STOP_ORDER.index('recorder')] if n in self.children]
        for name in first:
            _interrupt(self.children[name].proc)
        self._wait_for_neutral()
        for name in self.children:
            _interrupt(self.children[name].proc)
        codes = _stop_together([child.proc for child in self.children.values()])
        failures = []
        for child, code in zip(self.children.values(), codes, strict=True):
            child.close()
            if code not in (0, -signal.SIGINT, None):
                failures.append(child.why())
            if child.log_error:
                failures.append(child.log_error)
        if 'recorder' in self.children:
            failures += self._check_recording(self.children['recorder'])
        return failures

    def _wait_for_neutral(self) -> None:
        """Until the driver ended (its shutdown sends and publishes the neutral frames and
        closes the port before it exits), at most STOP_GRACE[0]."""
        driver = self.children.get('servo_driver')
        if driver is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                driver.proc.wait(timeout=STOP_GRACE[0])
        time.sleep(DELIVERY_TIME)  # its last frames reach the recorder

    def _check_recording(self, recorder: Managed) -> list[str]:
        """What the recording lost; a file left by a recorder that died is repaired."""
        failures = []
        lost = sum(int(value) for value in statuses(recorder.name, recorder.lines, DROPPED))
        if lost:
            failures.append(f'the recording lost {lost} messages (logs/recorder.log)')
        path = self.run_dir / 'session.mcap'
        if recorder.proc.returncode != 0 and path.exists():
            try:
                repaired = recover(path)
            except RecordingError as error:
                failures.append(f'recording not repaired: {error}')
            else:
                if repaired.original is not None:
                    failures.append(
                        f'recording repaired: {repaired.path} ({repaired.messages} messages; '
                        f'the damaged file is {repaired.original.name})'
                    )
        return failures


def _interrupt(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)


def _stop_together(procs: list[subprocess.Popen]) -> list[int | None]:
    """SIGINT to all, then SIGTERM, then SIGKILL to those still running after each grace
    period; return their exit codes."""
    for sig, grace in ((signal.SIGINT, STOP_GRACE[0]), (signal.SIGTERM, STOP_GRACE[1])):
        running = [p for p in procs if p.poll() is None]
        for proc in running:
            proc.send_signal(sig)
        deadline = time.monotonic() + grace
        for proc in running:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                continue
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return [proc.returncode for proc in procs]


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='session',
        description=__doc__.split('\n\n')[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('file', type=Path, help='session description (YAML)')
    parser.add_argument(
        '--duration', type=float, help='stop after this many seconds (from all nodes up)'
    )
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


def install_stop_handlers(runner: SessionRunner) -> None:
    """SIGINT, SIGTERM and SIGHUP: the orderly stop (a second one changes nothing)."""
    on_stop_signal(runner.request_stop)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    overrides = list(args.set)
    if args.cycles is not None:
        if args.cycles < 1:
            say('session: --cycles must be at least 1', error=True)
            return 2
        overrides.append(f'gait.cycles={args.cycles}')
    option = '--run-dir' if args.run_dir else '--runs'
    session = prepare(args.file, overrides, args.run_dir or args.runs, option, args.check)
    if isinstance(session, int):
        return session
    runs = args.runs or Path(session.config.recording.directory)
    run_dir = args.run_dir or runs / run_folder_name(session.name)
    runner = SessionRunner(
        session, run_dir.resolve(), args.duration, echo=not args.quiet, preflight=args.preflight
    )
    install_stop_handlers(runner)
    try:
        return runner.run()
    except SessionFailure as error:
        say(f'session: {error}', error=True)
        return 1


if __name__ == '__main__':
    sys.exit(main())
