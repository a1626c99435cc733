"""Mocap input from OptiTrack Motive over NatNet: a receive thread and the frame conversion.

The thread polls a `NatNetClient` and hands over each frame at once (not on an executor
timer), stamped on the caller's clock from Motive's frame times (`FrameClock`). Every frame
passes `FrameCheck` first: a frame with a bad wire value is dropped and counted by reason
before any number of it reaches the clock or the tracker. Whatever fails in the input path
(a socket, the client, a bug) is caught: the failure is counted and kept for diagnostics
(ERROR), and the input restarts with a new client after RESTART_DELAY.
`FrameConverter` maps rigid bodies to links through the mocap mapping, re-resolving names
whenever the client adopts new model definitions (a mapping that names rigid bodies waits for
the first ones); rigid bodies of no link are reported once each and ignored. Definitions that
do not define a name of the mapping, or that are stale (STALE_FRAMES checked frames in a row
stream a rigid body they do not define: the definitions are asked for again), are a problem
the input reports (ERROR on /diagnostics), as is a set the client refused as inconsistent.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence

from swimmer_driver.mocap.diagnostics import InputCounters
from swimmer_driver.mocap.frame_check import FrameCheck
from swimmer_driver.mocap.mapping import MocapMapping
from swimmer_driver.mocap.planar import PlanarPose, planar_pose
from swimmer_driver.mocap.tracker import MocapSample, SampleSink
from swimmer_driver.natnet.client import ClientConfig, NatNetClient
from swimmer_driver.natnet.frame import Frame
from swimmer_driver.natnet.model_def import ModelDefinitions
from swimmer_model.thread_priority import raise_thread_priority
from swimmer_model.units import NS_PER_S

log = logging.getLogger(__name__)

MAX_LATENCY = 10.0  # [s] a tick-stamp latency beyond this is corrupt, reported as 0
POLL_TIMEOUT = 0.1  # [s] longest wait for a frame before checking for stop
RESTART_DELAY = 0.5  # [s] after an input failure, before the input starts again
STALE_FRAMES = 10  # frames in a row with rigid bodies the definitions lack: they are stale


class FrameConverter:
    """NatNet frames -> MocapSamples of an n-link swimmer."""

    def __init__(self, mapping: MocapMapping, n_links: int) -> None:
        self.mapping = mapping
        self.n_links = n_links
        self.unknown_ids: set[int] = set()  # streamed rigid bodies of no link
        self.unusable = 0  # tracked rigid bodies whose pose held no usable number
        self.early = 0  # frames before the model definitions that names need
        self._needs_names = any(entry.name for entry in mapping.entries)
        self._definitions: ModelDefinitions | None = None
        self._link_of_id = self._resolve(None)
        self._undefined: set[int] = set()  # streamed ids the definitions lack, this run
        self._undefined_frames = 0  # checked frames in a row streaming such ids

    def set_definitions(self, definitions: ModelDefinitions | None) -> None:
        """Adopt the server's model definitions (names -> ids), when they are new."""
        if definitions is not None and definitions is not self._definitions:
            self._definitions = definitions
            self._link_of_id = self._resolve(definitions.rigid_body_ids())
            self.unknown_ids.clear()
            self._undefined, self._undefined_frames = set(), 0

    @property
    def link_of_id(self) -> dict[int, int]:
        """Rigid body id -> link, as resolved from the definitions in use."""
        return self._link_of_id

    @property
    def stale(self) -> bool:
        """Whether the frames have streamed rigid bodies the definitions lack for
        STALE_FRAMES frames in a row."""
        return self._undefined_frames >= STALE_FRAMES

    def definitions_problem(self) -> str:
        """What is wrong with the definitions in use ('' if nothing, or none yet)."""
        if self._definitions is None:
            return ''
        defined = self._definitions.rigid_body_ids()
        missing = [e.name for e in self.mapping.entries if e.name and e.name not in defined]
        if missing:
            return f'model definitions define no rigid body named {", ".join(missing)}'
        if self.stale:
            ids = ' '.join(map(str, sorted(self._undefined)))
            return f'model definitions stale: the frames stream rigid bodies {ids} undefined'
        return ''

    def _resolve(self, defined: dict[str, int] | None) -> dict[int, int]:
        resolution = self.mapping.resolve(defined)
        for warning in resolution.warnings:
            log.warning('mocap mapping: %s', warning)
        return resolution.link_of_id

    def convert(self, frame: Frame, clock_frequency_hz: int = 0) -> MocapSample | None:
        """The frame's link poses (None where untracked or absent), at Motive's frame time;
        None for a frame that cannot be mapped yet (no model definitions)."""
        if self._needs_names and self._definitions is None:
            self.early += 1
            return None
        self._note_undefined(frame)
        links: list[PlanarPose | None] = [None] * self.n_links
        errors = [math.nan] * self.n_links
        for body in frame.rigid_bodies:
            link = self._link_of_id.get(body.id)
            if link is None:
                if body.id not in self.unknown_ids:
                    self.unknown_ids.add(body.id)
                    log.warning(
                        'rigid body id %d is no link of the mocap mapping: ignored', body.id
                    )
                continue
            if not body.tracking_valid:
                continue
            pose = planar_pose(body.position, body.orientation, self.mapping.up_axis)
            if pose is None:
                self.unusable += 1
            else:
                errors[link] = body.mean_error
            links[link] = pose
        return MocapSample(
            frame.frame_number,
            frame.timestamp,
            tuple(links),
            _system_latency(frame, clock_frequency_hz),
            tuple(errors),
        )

    def _note_undefined(self, frame: Frame) -> None:
        if self._definitions is None:
            return
        defined = self._definitions.rigid_body_names()
        undefined = {body.id for body in frame.rigid_bodies if body.id not in defined}
        if undefined:
            self._undefined |= undefined
            self._undefined_frames += 1
        else:
            self._undefined, self._undefined_frames = set(), 0


class FrameClock:
    """Stamps [ns] on the local clock from Motive's own frame times.

    Receipt times jitter with the network and the scheduler (a 20 ms stall moves a sample
    into the wrong gait cycle); Motive's frame times do not. The offset between the two
    clocks is the smallest receipt delay seen, the usual estimate for one-way time transfer;
    it may rise by at most DRIFT per second so it follows a drifting clock, and it is
    re-learnt when Motive's time goes backwards or jumps (a restart, a new take). A stamp
    is Motive's time plus that offset: exposure-regular, never later than the receipt, and
    always increasing.
    """

    DRIFT = 1e-4  # [s/s] the most the clocks may drift apart (100 ppm)
    JUMP = 1.0  # [s] a step in Motive's time that is a restart, not a frame

    def __init__(self) -> None:
        self._offset_ns: int | None = None
        self._last_time = -math.inf
        self._last_ns = 0

    def stamps(self, received_ns: int, times: Sequence[float]) -> list[int]:
        """Stamps of frames with Motive times `times` [s] that arrived together at
        `received_ns`."""
        result = []
        for time in times:
            if not math.isfinite(time):
                raise ValueError(f'frame time {time} is not a finite number')
            delay_ns = received_ns - round(time * NS_PER_S)
            step = time - self._last_time
            if self._offset_ns is None or not 0 <= step < self.JUMP:
                self._offset_ns = delay_ns
            else:
                allowed = self._offset_ns + round(self.DRIFT * step * NS_PER_S)
                self._offset_ns = min(allowed, delay_ns)
            self._last_time = time
            stamp = round(time * NS_PER_S) + self._offset_ns
            self._last_ns = max(stamp, self._last_ns + 1)
            result.append(self._last_ns)
        return result


def _system_latency(frame: Frame, clock_frequency_hz: int) -> float:
    """Motive's exposure-to-transmit latency [s]; 0 when the frame carries no tick stamps."""
    if clock_frequency_hz <= 0 or not 0 < frame.camera_mid_exposure <= frame.transmit:
        return 0.0
    latency = frame.system_latency(clock_frequency_hz)
    return latency if latency <= MAX_LATENCY else 0.0


class NatNetInput:
    """Receives NatNet frames on a thread of its own; start() / stop()."""

    def __init__(
        self,
        config: ClientConfig,
        converter: FrameConverter,
        sink: SampleSink,
        clock_ns: Callable[[], int],
    ) -> None:
        self.config = config
        self.client = NatNetClient(config)
        self.converter = converter
        self.check = FrameCheck()
        self._sink = sink
        self._clock_ns = clock_ns
        self.sink_errors = 0  # frames whose handling raised
        self.failures = 0  # times the input path failed and was restarted
        self.last_failure = ''
        self._frame_clock = FrameClock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, name='natnet-input', daemon=True)

    def start(self) -> None:
        """Bind the sockets (OSError if they cannot be) and start receiving."""
        self.client.open()
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and close the client."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self.client.close()

    def status(self) -> dict[str, str]:
        """Input counters for diagnostics."""
        stats, info = self.client.stats, self.client.server_info
        dropped = self.check.dropped
        return {
            'input': 'natnet',
            'server': f'{self.client.config.server_address}:{self.client.config.command_port}',
            'client state': self.client.state.value,
            'server application': f'{info.app_name} {info.app_version}' if info else '',
            'natnet version': str(self.client.version or ''),
            'decode errors': str(stats.decode_errors),
            'reconnects': str(stats.reconnects),
            'unknown rigid bodies': ' '.join(map(str, sorted(self.converter.unknown_ids))),
            'unusable poses': str(self.converter.unusable),
            'frames before model definitions': str(self.converter.early),
            'model definitions': self._definitions_problem() or 'consistent',
            'unhandled frames': str(self.sink_errors),
            'frames dropped by check': str(self.check.dropped_total),
            **{f'dropped: {reason}': str(count) for reason, count in sorted(dropped.items())},
            'stream restarts seen': str(self.check.restarts),
            'input failures': str(self.failures),
            'last input failure': self.last_failure,
            'receiving': 'yes' if self.running else 'no',
            'last error': stats.last_error,
        }

    def counters(self) -> InputCounters:
        """Totals for the bridge's health report."""
        rejected = self.check.dropped_total + self.client.stats.decode_errors
        return InputCounters(rejected, self.failures, self.running, self._definitions_problem())

    def _definitions_problem(self) -> str:
        return self.client.definitions_problem or self.converter.definitions_problem()

    @property
    def running(self) -> bool:
        """The receive thread is alive (it ends only on stop())."""
        return self._thread.is_alive()

    def _receive(self) -> None:
        # the frames' cadence matters beside other work: said once, what was granted
        log.info('NatNet input thread: %s', raise_thread_priority())
        while not self._stop.is_set():
            try:
                self._receive_once()
            except Exception as error:  # the input path failed: say so, start it again
                self._restart(error)

    def _receive_once(self) -> None:
        frames = self.client.poll(POLL_TIMEOUT)
        if frames:
            info = self.client.server_info
            self.handle(
                frames,
                self._clock_ns(),
                self.client.model_definitions,
                info.clock_frequency_hz if info else 0,
            )

    def handle(
        self,
        frames: Sequence[Frame],
        received_ns: int,
        definitions: ModelDefinitions | None,
        clock_frequency_hz: int,
    ) -> None:
        """Check, stamp, convert and hand over frames that arrived together at
        `received_ns` [ns], under the server's current model definitions."""
        good = [frame for frame in frames if not self.check.check(frame)]
        if not good:
            return
        stamps = self._frame_clock.stamps(received_ns, [f.timestamp for f in good])
        self.converter.set_definitions(definitions)
        for frame, stamp_ns in zip(good, stamps, strict=True):
            try:
                sample = self.converter.convert(frame, clock_frequency_hz)
                if self.converter.stale:
                    self.client.refresh_definitions(self.converter.definitions_problem())
                if sample is not None:
                    self._sink(sample, stamp_ns)
            except Exception as error:  # keep receiving: one bad frame must not end input
                self.sink_errors += 1
                log.error(
                    'frame %d not handled: %s: %s',
                    frame.frame_number,
                    type(error).__name__,
                    error,
                )

    def _restart(self, error: Exception) -> None:
        """Replace the client after a failure (its sockets may be broken)."""
        self.failures += 1
        self.last_failure = f'{type(error).__name__}: {error}'
        log.error('NatNet input failed (%s): restarting in %g s', self.last_failure, RESTART_DELAY)
        try:
            self.client.close()
        except Exception as close_error:  # a broken socket may not even close
            log.error('closing the failed NatNet client: %s', close_error)
        if self._stop.wait(RESTART_DELAY):
            return
        self.client = NatNetClient(self.config)
        self._frame_clock = FrameClock()
        try:
            self.client.open()
        except OSError as open_error:
            self.failures += 1
            self.last_failure = f'cannot open the NatNet sockets: {open_error}'
            log.error('NatNet input: %s', self.last_failure)
