"""The simulated pool lab as one plain process: RF module + servos, pool, Motive.

`SimHardware` runs the simulated transmitter and servos (MULTI frames on a pty or on TCP
127.0.0.1), the pool driven by the servos' true angles, and a Motive-like NatNet server on
127.0.0.1 (unicast) streaming the rigid bodies the pool's Motive view fits from its markers,
one pool step per mocap frame. Optionally it writes the ground truth CSV, and drives the
servos from the session's gait itself (`gait_standalone`) for a pool without a driver.

`load_sim_session` reads what it needs from a session description (swimmer_bringup's
session YAML): session.robot/servos/mocap (relative to the session file) and
session.hardware.sim, after `key.sub=value` overrides of the session mapping (YAML values).
The servos, the receiver and Motive run on the rig's truth (session.hardware.sim.rig,
`sim.rig`), not on the calibration file the driver reads. No ROS.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from swimmer_driver.mocap.mapping import MocapConfigError, load_mocap
from swimmer_driver.natnet.frame import RigidBody
from swimmer_driver.natnet.server import DEFAULT_RATE_HZ, MAX_RATE_HZ, NatNetServer, ServerConfig
from swimmer_driver.natnet.version import SUPPORTED_VERSIONS, Version
from swimmer_driver.servo.calibration import Calibration, CalibrationError, load_calibration
from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.sim.markers import (
    DEFAULT_OCCLUSION_DURATION,
    FrameDrops,
    MocapBody,
    MotiveSettings,
    MotiveView,
)
from swimmer_driver.sim.pool import (
    DEFAULT_POOL_DELTA,
    POOL_LENGTH,
    POOL_WIDTH,
    PoolSettings,
    SimulatedPool,
    TruthRecorder,
)
from swimmer_driver.sim.rig import Backlash, RigConfigError, RigSettings, RigWiring, parse_rig
from swimmer_driver.sim.servos import ServoBank
from swimmer_driver.sim.transmitter import LOOPBACK, SimTransmitter
from swimmer_model.config.robot import RobotConfig, RobotConfigError, load_robot
from swimmer_model.config.yaml_file import read_section
from swimmer_model.gaits.schedule import GaitRefused, GaitSchedule, GaitSpec

DEFAULT_START_POSE = (POOL_LENGTH / 2.0, POOL_WIDTH / 2.0, 0.0)
"""The pool's centre, heading along x [m, m, rad]."""
DEFAULT_NATNET_VERSION = Version(4, 1)


class SimConfigError(ValueError):
    """A session that the simulated hardware cannot run; the message names file and key."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class _Interval(NamedTuple):
    """Allowed values of a setting: low..high, each end open or closed."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def __str__(self) -> str:
        return (
            f'{"(" if self.low_open else "["}{self.low:g}, {self.high:g}'
            f'{")" if self.high_open else "]"}'
        )


_INTERVALS = {
    'pool_delta': _Interval(0.0, 1.0, low_open=True),
    'mocap_rate': _Interval(0.0, MAX_RATE_HZ, low_open=True),
    'marker_noise': _Interval(0.0, math.inf),
    'occlusion_rate': _Interval(0.0, 1.0, high_open=True),
    'occlusion_duration': _Interval(0.0, math.inf, low_open=True),
    'drop_rate': _Interval(0.0, 1.0, high_open=True),
    'drag': _Interval(0.0, math.inf),
}


def _number(value: Any, where: str, interval: _Interval) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SimConfigError(f'{where}: must be a finite number, got {value!r}')
    if value not in interval:
        raise SimConfigError(f'{where}: must be in {interval}, got {value!r}')
    return float(value)


def _vector(value: Any, size: int, where: str) -> tuple[float, ...]:
    if not (
        isinstance(value, list)
        and len(value) == size
        and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        )
    ):
        raise SimConfigError(f'{where}: must be a list of {size} finite numbers, got {value!r}')
    return tuple(float(v) for v in value)


def _natnet_version(value: Any, where: str) -> Version:
    try:
        version = Version.parse(str(value))
    except ValueError:
        version = None
    if version not in SUPPORTED_VERSIONS:
        raise SimConfigError(
            f'{where}.natnet_version: must be one of '
            f'{", ".join(map(str, SUPPORTED_VERSIONS))}, got {value!r}'
        )
    return version


@dataclass(frozen=True)
class SimSettings:
    """session.hardware.sim: the simulated water, Motive and start.

    pool_delta: added-mass factor of the pool's water; natnet_version: bitstream;
    mocap_rate [Hz]; marker_noise [m] per coordinate; occlusion_rate: fraction of
    link-frames untracked; occlusion_duration [s]; drop_rate: fraction of frames never sent;
    drag [1/s]; current (vx, vy) [m/s]; start_pose (x, y, beta) [m, m, rad] of the base link
    in the pool frame; seed of the noise, occlusions and drops.
    """

    pool_delta: float = DEFAULT_POOL_DELTA
    natnet_version: Version = DEFAULT_NATNET_VERSION
    mocap_rate: float = DEFAULT_RATE_HZ
    marker_noise: float = 0.0
    occlusion_rate: float = 0.0
    occlusion_duration: float = DEFAULT_OCCLUSION_DURATION
    drop_rate: float = 0.0
    drag: float = 0.0
    current: tuple[float, float] = (0.0, 0.0)
    start_pose: tuple[float, float, float] = DEFAULT_START_POSE
    seed: int = 0

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> SimSettings:
        """Validate a parsed session.hardware.sim mapping; `where` prefixes errors."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SimConfigError(
                f'{where}: unknown key {unknown[0]!r} (known: {", ".join(sorted(known))})'
            )
        values: dict[str, Any] = {}
        for key, interval in _INTERVALS.items():
            if key in data:
                values[key] = _number(data[key], f'{where}.{key}', interval)
        if 'natnet_version' in data:
            values['natnet_version'] = _natnet_version(data['natnet_version'], where)
        for key, size in (('current', 2), ('start_pose', 3)):
            if key in data:
                values[key] = _vector(data[key], size, f'{where}.{key}')
        if 'seed' in data:
            seed = data['seed']
            if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
                raise SimConfigError(f'{where}.seed: must be an integer >= 0, got {seed!r}')
            values['seed'] = seed
        return cls(**values)


@dataclass(frozen=True)
class SimSession:
    """What the simulated hardware takes from a session description."""

    path: Path
    robot: RobotConfig
    calibration: Calibration
    bodies: tuple[MocapBody, ...]
    up_axis: str
    settings: SimSettings
    gait: Mapping[str, Any]
    rig: RigSettings = RigSettings()

    def gait_spec(self) -> GaitSpec:
        """The session's gait (session.gait) as the gait generator would run it, unchecked
        (GaitSchedule.start checks it)."""
        fields = {f.name for f in dataclasses.fields(GaitSpec)}
        return GaitSpec(
            **{
                key: tuple(value) if isinstance(value, list) else value
                for key, value in self.gait.items()
                if key in fields
            }
        )


def load_sim_session(path: str | Path, overrides: Iterable[str] = ()) -> SimSession:
    """Read a session description and its robot, servo and mocap files for the simulation."""
    path = Path(path).resolve()
    session, _ = read_section(path, 'session', overrides, SimConfigError)
    files = {}
    for key in ('robot', 'servos', 'mocap'):
        if not isinstance(session.get(key), str) or not session[key]:
            raise SimConfigError(f'{path}: session.{key} must name a file')
        files[key] = path.parent / session[key]
    hardware = session.get('hardware')
    sim = hardware.get('sim', {}) if isinstance(hardware, dict) else None
    if not isinstance(sim, dict):
        raise SimConfigError(f'{path}: session.hardware.sim must be a mapping')
    gait = session.get('gait', {})
    if not isinstance(gait, dict):
        raise SimConfigError(f'{path}: session.gait must be a mapping')
    try:
        robot = load_robot(files['robot'])
        calibration = load_calibration(files['servos'])
        mapping = load_mocap(files['mocap'], robot.swimmer.n_links)
    except (RobotConfigError, CalibrationError, MocapConfigError) as error:
        raise SimConfigError(f'{path}: {error}') from None
    if calibration.names != robot.joint_names:
        raise SimConfigError(
            f'{path}: servo calibration joints {calibration.names} differ '
            f"from the robot's joints {robot.joint_names}"
        )
    sim = dict(sim)
    where = f'{path}: session.hardware.sim'
    try:
        rig = parse_rig(sim.pop('rig', None), f'{where}.rig')
        RigWiring(rig, calibration, f'{where}.rig')
    except RigConfigError as error:
        raise SimConfigError(str(error)) from None
    bodies = []
    for entry in mapping.entries:
        if entry.name is None or entry.id is None:
            raise SimConfigError(
                f'{files["mocap"]}: {entry}: the simulated Motive needs both a name and an id'
            )
        bodies.append(MocapBody(entry.link, entry.name, entry.id))
    if rig.rigid_bodies is not None:
        bodies = [MocapBody(body.link, body.name, body.id) for body in rig.rigid_bodies]
    up_axis = rig.motive_up_axis or mapping.up_axis
    settings = SimSettings.from_mapping(sim, where)
    return SimSession(path, robot, calibration, tuple(bodies), up_axis, settings, gait, rig)


class StandaloneGait:
    """Commands the servos from a gait schedule every `period` [s], quantised to MULTI
    channel values through the calibration, as frames from the servo driver would be, and
    turned into shaft angles by the rig's real servos (`wiring`)."""

    def __init__(
        self,
        schedule: GaitSchedule,
        calibration: Calibration,
        wiring: RigWiring,
        servos: ServoBank,
        clock: Callable[[], float] = time.monotonic,
        period: float = FRAME_PERIOD,
    ) -> None:
        self._schedule = schedule
        self._calibration = calibration
        self._wiring = wiring
        self._servos = servos
        self._clock = clock
        self._period = period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='sim-gait', daemon=True)
        self._error: BaseException | None = None

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        try:
            start, index = self._clock(), 0
            while not self._stop.wait(max(0.0, start + index * self._period - self._clock())):
                now = self._clock()
                setpoint = self._schedule.step(now - start)
                channels = self._calibration.angles_to_channels(setpoint.position).channels
                self._servos.command(self._wiring.channels_to_angles(channels), now)
                index += 1
        except BaseException as exc:  # handed to stop(), which re-raises it in the owner
            self._error = exc

    def stop(self) -> None:
        """Stop commanding; re-raise an error of the thread."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        if self._error is not None:
            raise RuntimeError('standalone gait thread failed') from self._error


class SimEndpoints(NamedTuple):
    """Where the simulated hardware listens: the servo port URL and the NatNet server."""

    serial_port: str
    natnet_address: str
    natnet_command_port: int


class SimHardware:
    """Transmitter + servos, pool and NatNet server of one session; start() / stop()."""

    def __init__(
        self,
        session: SimSession,
        *,
        truth_csv: str | Path | None = None,
        tcp_port: int | None = None,
        natnet_port: int = 0,
        gait_standalone: bool = False,
        clock: Callable[[], float] = time.monotonic,
        log: Callable[[str], None] = _stderr,
    ) -> None:
        settings = session.settings
        self.session = session
        self.wiring = RigWiring(session.rig, session.calibration)
        receiver = session.rig.receiver
        self.transmitter = SimTransmitter(
            self.wiring,
            tcp_port=tcp_port,
            clock=clock,
            rx_num=receiver.rx_num,
            telemetry=receiver.telemetry,
        )
        self.pool = SimulatedPool(
            session.robot.swimmer,
            Backlash(self.transmitter.servos.angles, self.wiring.backlash)
            if self.wiring.backlash.any()
            else self.transmitter.servos.angles,
            clock(),
            settings.start_pose,
            PoolSettings(delta=settings.pool_delta, drag=settings.drag, current=settings.current),
            log,
        )
        self.view = MotiveView(
            self.pool.swimmer,
            session.bodies,
            settings.mocap_rate,
            MotiveSettings(
                settings.marker_noise,
                settings.occlusion_rate,
                settings.occlusion_duration,
                session.up_axis,
            ),
            settings.seed,
        )
        self._server_config = ServerConfig(
            version=settings.natnet_version,
            rate_hz=settings.mocap_rate,
            address=LOOPBACK,
            command_port=natnet_port,
            multicast=False,
            dropped_frames=FrameDrops(settings.drop_rate, settings.seed),
        )
        self._gait = None
        if gait_standalone:
            schedule = GaitSchedule(session.robot)
            try:
                schedule.start(session.gait_spec())
            except (GaitRefused, TypeError) as error:  # TypeError: a value of the wrong type
                raise SimConfigError(f'{session.path}: session.gait: {error}') from None
            self._gait = StandaloneGait(
                schedule, session.calibration, self.wiring, self.transmitter.servos, clock
            )
        self._truth_csv = truth_csv
        self._truth: TruthRecorder | None = None
        self.server: NatNetServer | None = None
        self._clock = clock
        self._origin: float | None = None
        self._stopped = False

    def start(self) -> SimEndpoints:
        """Open the servo port and the NatNet server, start streaming and (standalone) the
        gait; on failure everything opened is closed again."""
        try:
            serial_port = self.transmitter.start()
            if self._truth_csv is not None:
                self._truth = TruthRecorder(
                    self._truth_csv,
                    self.session.calibration.names,
                    [link.name for link in self.pool.swimmer.links],
                    self.pool.state.t,
                )
            self.server = NatNetServer(self.view.descriptions(), self._frame, self._server_config)
            self.server.start()
            if self._gait is not None:
                self._gait.start()
        except BaseException:
            self.stop()
            raise
        return SimEndpoints(serial_port, LOOPBACK, self.server.command_port)

    def _frame(self, frame_number: int, timestamp: float) -> Sequence[RigidBody]:
        """The NatNet server's pose source: advance the pool to the frame, observe it."""
        now = self._clock()
        if self._origin is None:
            self._origin = now - timestamp
        # Frames are exposed on a regular clock; never step the pool past the present.
        state = self.pool.advance(min(self._origin + timestamp, now))
        bodies = self.view.observe(state.link_poses)
        if self._truth is not None:
            self._truth.record(state, frame_number, timestamp)
        return bodies

    def stop(self) -> None:
        """Stop the gait, the server and the transmitter, close the truth CSV (idempotent);
        re-raise the first failure of a component's thread."""
        if self._stopped:
            return
        self._stopped = True
        errors: list[BaseException] = []
        stops = [
            self._gait.stop if self._gait is not None else None,
            self.server.stop if self.server is not None else None,
            self.transmitter.stop,
            self._truth.close if self._truth is not None else None,
        ]
        for stop in filter(None, stops):
            try:
                stop()
            except Exception as error:  # stop the rest before reporting
                errors.append(error)
        if errors:
            raise errors[0]

    def counters(self) -> str:
        """One line of counters: frames streamed and servo frames followed."""
        receiver = self.transmitter.receiver
        stats = self.server.stats if self.server is not None else None
        streamed = (
            f'natnet_frames={stats.frames_sent} dropped={stats.frames_dropped} '
            f'skipped={stats.frames_skipped} pose_errors={stats.pose_errors} '
            if stats is not None
            else ''
        )
        return (
            f'{streamed}multi_frames={receiver.counters.frames} '
            f'failsafes={receiver.counters.failsafes}'
        )

    def __enter__(self) -> SimHardware:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()
