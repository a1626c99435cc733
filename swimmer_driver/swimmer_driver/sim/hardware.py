"""The simulated pool lab as one plain process: RF module + servos, pool, Motive.

`SimHardware` runs the simulated transmitter and servos (MULTI frames on a pty or on TCP
127.0.0.1), the pool driven by the servos' true angles, and a Motive-like NatNet server on
127.0.0.1 (unicast) streaming the rigid bodies the pool's Motive view fits from its markers,
one pool step per mocap frame. Optionally it writes the ground truth CSV, and drives the
servos from its setup's gait itself (`gait_standalone`) for a pool without a driver.

It runs from a `SimSetup` (sim/configuration.py: its own resolved file). The servos, the
receiver and Motive run on the rig's truth (`settings.rig`), not on the calibration file the
driver reads; the pool's servo imperfections (`settings.servos`) act on top of the rig's
servos. No ROS. The settings, their presets and effects: sim/schema.py and sim/settings.py.
"""

from __future__ import annotations

import random
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

from swimmer_driver.natnet.frame import RigidBody
from swimmer_driver.natnet.server import NatNetServer, ServerConfig
from swimmer_driver.natnet.version import Version
from swimmer_driver.servo.calibration import Calibration
from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.sim.configuration import SimSetup, config_error
from swimmer_driver.sim.markers import FrameDrops, MotiveSettings, MotiveView
from swimmer_driver.sim.pool import SimulatedPool, TruthRecorder
from swimmer_driver.sim.rig import RigWiring
from swimmer_driver.sim.row_file import RowFile, raise_error
from swimmer_driver.sim.servos import ServoBank
from swimmer_driver.sim.settings import pool_settings, servo_errors
from swimmer_driver.sim.transmitter import LOOPBACK, SimTransmitter
from swimmer_model.gait_generator.schedule import GaitSchedule
from swimmer_model.gaits.values import GaitRefused


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class StandaloneGaitRunner:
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


class WireLog:
    """Every frame the simulated receiver followed, decoded to joint angles, one CSV row
    each (`t` [s, monotonic clock], then one column per joint [rad]), flushed per row so a
    killed process leaves all of it: what a test reads as "the wire". A write the disk
    refuses goes to `on_error` once and ends the file (sim/row_file.py)."""

    def __init__(
        self,
        path: str | Path,
        calibration: Calibration,
        on_error: Callable[[Path, OSError], None] = raise_error,
    ) -> None:
        self._calibration = calibration
        self.file = RowFile(path, ['t', *calibration.names], on_error, lineterminator='\n')

    def record(self, frame, now: float) -> None:
        angles = self._calibration.channels_to_angles(frame.channels)
        self.file.write([f'{now:.6f}', *(f'{a:.6f}' for a in angles)])

    def close(self) -> None:
        self.file.close()


class SimEndpoints(NamedTuple):
    """Where the simulated hardware listens: the servo port URL and the NatNet server."""

    serial_port: str
    natnet_address: str
    natnet_command_port: int


class SimHardware:
    """Transmitter + servos, pool and NatNet server of one setup; start() / stop()."""

    def __init__(
        self,
        setup: SimSetup,
        *,
        truth_csv: str | Path | None = None,
        wire_csv: str | Path | None = None,
        gait_standalone: bool = False,
        clock: Callable[[], float] = time.monotonic,
        log: Callable[[str], None] = _stderr,
    ) -> None:
        settings = setup.settings
        self.setup = setup
        swimmer = setup.robot.swimmer
        self.write_error: str | None = None  # the first file the disk refused, and why
        self._log = log
        self._refusal = threading.Lock()  # the truth and the wire fail on their own threads
        wire = None if wire_csv is None else WireLog(wire_csv, setup.calibration, self._refused)
        self._wire = wire
        self.wiring = RigWiring(setup.rig, setup.calibration)
        receiver = setup.rig.receiver
        self.transmitter = SimTransmitter(
            self.wiring,
            tcp_port=setup.serial_tcp_port,
            servo_errors=self.wiring.with_backlash(
                servo_errors(settings, swimmer.n_joints, setup.source)
            ),
            clock=clock,
            on_frame=self._wire.record if self._wire is not None else None,
            rx_num=receiver.rx_num,
            telemetry=receiver.telemetry,
        )
        self.pool = SimulatedPool(
            swimmer,
            self.transmitter.servos.angles,
            clock(),
            settings.start_pose,
            pool_settings(settings, swimmer, setup.pool),
            log,
        )
        self.view = MotiveView(
            self.pool.swimmer,
            setup.bodies,
            settings.mocap_rate,
            MotiveSettings(
                settings.marker_noise,
                settings.occlusion_rate,
                settings.occlusion_duration,
                setup.up_axis,
                settings.flip_rate,
                settings.flip_duration,
            ),
            settings.seed,
        )
        self._jitter = random.Random(f'{settings.seed}:latency')
        self._server_config = ServerConfig(
            version=Version.parse(settings.natnet_version),
            rate_hz=settings.mocap_rate,
            address=LOOPBACK,
            command_port=setup.natnet_port,
            multicast=False,
            dropped_frames=FrameDrops(settings.drop_rate, settings.seed),
        )
        self._gait = None
        if gait_standalone:
            if setup.gait is None:
                raise config_error(setup.source, 'gait', 'missing: --gait-standalone runs it')
            schedule = GaitSchedule(setup.robot)
            try:
                schedule.start(setup.gait.spec())
            except GaitRefused as error:
                raise config_error(setup.source, f'gait.{error.key}', str(error)) from None
            self._gait = StandaloneGaitRunner(
                schedule, setup.calibration, self.wiring, self.transmitter.servos, clock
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
                    self.setup.calibration.names,
                    [link.name for link in self.pool.swimmer.links],
                    self.pool.state.t,
                    self._refused,
                )
            self.server = NatNetServer(self.view.descriptions(), self._frame, self._server_config)
            self.server.start()
            if self._gait is not None:
                self._gait.start()
        except BaseException:
            self.stop()
            raise
        return SimEndpoints(serial_port, LOOPBACK, self.server.command_port)

    def _refused(self, path: Path, error: OSError) -> None:
        """A file the disk refused: said in one line, for the first only; the frames go on."""
        with self._refusal:
            if self.write_error is not None:
                return
            self.write_error = f'{path}: {error.strerror or error}'
        self._log(f'sim_hardware: cannot write {self.write_error}; its rows stop there')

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
        jitter = self.setup.settings.latency_jitter
        if jitter > 0.0:  # Motive's processing time varies: the frame leaves later
            time.sleep(min(abs(self._jitter.gauss(0.0, jitter)), 0.5 / self._server_config.rate_hz))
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
            self._wire.close if self._wire is not None else None,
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
            f'failsafes={receiver.counters.failsafes} '
            f'wall_contacts={self.pool.contact_count} '
            f'flipped_link_frames={self.view.flipped_frames}'
        )

    def __enter__(self) -> SimHardware:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()
