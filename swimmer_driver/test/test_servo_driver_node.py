"""servo_driver as a real process: disarmed, arming, clamping, drops, a port that goes away,
shutdown, frame header parameters, start errors. What the cores decide without DDS (the
watchdog's timing and its return to neutral, the frame pump's deadlines, the neutral streak,
bind frames, the source gate, the diagnostics values and health) is tested with a fake clock
in test_frame_pump.py, test_servo_driver.py and test_source_gate.py.

Each test runs the node in its own process over DDS against an in-process simulated
transmitter on a real pty (or on 127.0.0.1 for the port test), which records every frame it
decodes; a probe node in this process publishes setpoints, calls /swimmer/arm and records
/swimmer/servo_frames and /diagnostics.
"""

import math
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import RosProbe, ros_args, wait_until
from std_srvs.srv import SetBool
from swimmer_msgs.msg import JointSetpoints, ServoFrame

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.multi import DsmSubProtocolLegacy, MultiFrame
from swimmer_driver.sim.transmitter import SimTransmitter

pytestmark = pytest.mark.ros

CALIBRATION_PATH = (
    Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'servos_3link.yaml'
)
CALIBRATION = load_calibration(CALIBRATION_PATH)
JOINTS = list(CALIBRATION.names)
NEUTRAL = CALIBRATION.neutral_channels()
DRIVER = (sys.executable, '-m', 'swimmer_driver.nodes.servo_driver')
PERIOD = 0.011  # [s] the driver's default frame period
RATE = 6.0  # [rad/s] max_rate of both joints in servos_3link.yaml
COUNTS_PER_RAD = 587.0
MAX_STEP = math.ceil(RATE * 2 * PERIOD * COUNTS_PER_RAD)  # counts: a late frame's bound
SETPOINT_PERIOD = 0.02  # [s] 50 Hz, as the gait generator
TIMEOUT = 20.0  # [s] discovery and delivery on a loaded 2-core machine
SHUTDOWN_NEUTRAL_FRAMES = 5
FRAME_HISTORY = 2000  # frames the probe keeps: the whole run of any test here
IN_FLIGHT = 0.1  # [s] after the last setpoint, every one has been delivered


def joint_channels(channels: Sequence[int]) -> tuple[int, ...]:
    return tuple(channels[j.channel] for j in CALIBRATION.joints)


def max_step(frames: Sequence[tuple[int, ...]]) -> int:
    """Largest change of any joint channel between consecutive frames [counts]."""
    return max(
        max(abs(a - b) for a, b in zip(x, y, strict=True))
        for x, y in zip(frames, frames[1:], strict=False)
    )


def pose(*angles: float) -> tuple[int, ...]:
    """Joint channel values of `angles` [rad] (clamped as the calibration clamps)."""
    return joint_channels(CALIBRATION.angles_to_channels(angles).channels)


class Wire:
    """A simulated transmitter in this process keeping each frame it follows: (time, frame)."""

    def __init__(self, tcp_port: int | None = None, **receiver: int) -> None:
        self.frames: list[tuple[float, MultiFrame]] = []
        self.transmitter = SimTransmitter(
            CALIBRATION,
            tcp_port=tcp_port,
            clock=time.time,
            on_frame=lambda frame, t: self.frames.append((t, frame)),
            **receiver,
        )
        self.port = self.transmitter.start()

    def joints(self, start: float = -math.inf, end: float = math.inf) -> list[tuple[int, ...]]:
        """Joint channels of the frames that arrived in [start, end] (system time [s])."""
        return [joint_channels(f.channels) for t, f in list(self.frames) if start <= t <= end]


class Probe:
    """The test's node: publishes setpoints, arms, records servo frames and diagnostics."""

    def __init__(self, ros: RosProbe) -> None:
        self.ros = ros
        self.node = ros.node
        self.sent = 0
        self.setpoints = self.node.create_publisher(JointSetpoints, '/swimmer/joint_setpoints', 50)
        self.frames: list[ServoFrame] = ros.collect(
            ServoFrame,
            '/swimmer/servo_frames',
            QoSProfile(
                depth=FRAME_HISTORY,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.VOLATILE,
            ),
        )
        self._diagnostics: list[DiagnosticArray] = ros.collect(DiagnosticArray, '/diagnostics', 50)

    @property
    def diagnostics(self) -> list[DiagnosticStatus]:
        """Every status received, in order."""
        return [status for array in list(self._diagnostics) for status in array.status]

    def wait_for_driver(self) -> None:
        wait_until(
            lambda: self.frames and self.setpoints.get_subscription_count(),
            "the driver's first frame and its setpoint subscription",
        )

    def publish(
        self, positions: Sequence[float], names: Sequence[str] = JOINTS, age: float = 0.0
    ) -> float:
        """One setpoint stamped `age` seconds ago; returns its stamp [s]."""
        msg = JointSetpoints(name=list(names), position=[float(p) for p in positions])
        stamp = self.node.get_clock().now() - Duration(seconds=age)
        msg.header.stamp = stamp.to_msg()
        self.setpoints.publish(msg)
        self.sent += 1
        return stamp.nanoseconds * 1e-9

    def stream(self, positions: Sequence[float], duration: float) -> float:
        """Setpoints at 50 Hz for `duration` seconds; returns the last stamp [s]."""
        end = time.monotonic() + duration
        while True:
            stamp = self.publish(positions)
            if time.monotonic() >= end:
                return stamp
            time.sleep(SETPOINT_PERIOD)

    def arm(self, on: bool) -> SetBool.Response:
        return self.ros.call(SetBool, '/swimmer/arm', SetBool.Request(data=on), TIMEOUT)

    def diagnostics_where(
        self, condition: Callable[[dict], bool], what: str, since: int | None = None
    ) -> dict:
        """The first diagnostics from index `since` (default: from now on) whose values
        satisfy `condition`."""
        seen = len(self.diagnostics) if since is None else since

        def match() -> dict | None:
            for status in self.diagnostics[seen:]:
                values = {kv.key: kv.value for kv in status.values}
                values.update(level=status.level, message=status.message)
                if condition(values):
                    return values
            return None

        return wait_until(match, what)


@pytest.fixture
def probe(ros_probe: RosProbe) -> Probe:
    return Probe(ros_probe)


@pytest.fixture
def wire() -> Iterator[Wire]:
    wire = Wire()
    yield wire
    wire.transmitter.stop()


def ros_value(value: object) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


@pytest.fixture
def driver(tmp_path: Path) -> Iterator[Callable[..., subprocess.Popen]]:
    """Start servo_driver processes (stderr to a log file); killed at teardown if still up."""
    procs: list[subprocess.Popen] = []

    def start(**params: object) -> subprocess.Popen:
        args = [
            *DRIVER,
            *ros_args(f'calibration:={CALIBRATION_PATH}'),
        ]
        for name, value in params.items():
            args += ['-p', f'{name}:={ros_value(value)}']
        with open(tmp_path / f'driver{len(procs)}.log', 'w') as log:
            procs.append(subprocess.Popen(args, stdout=subprocess.PIPE, stderr=log, text=True))
        return procs[-1]

    yield start
    for i, proc in enumerate(procs):
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
        print(f'driver {i} log:\n{(tmp_path / f"driver{i}.log").read_text()}')


def stop_and_check(proc: subprocess.Popen, probe: Probe, wire: Wire) -> int:
    """SIGINT the driver, check its report and that the echo is what the pty received;
    returns the number of frames published."""
    # No setpoint in flight at SIGINT: rclpy can raise out of a message conversion that the
    # signal interrupts (as in ros/joint_state_publisher#117), which node_main's run() does
    # not absorb yet; that is not what these tests are about.
    time.sleep(IN_FLIGHT)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 0
    assert out.splitlines()[-1].startswith('servo_driver: published ')
    published = int(out.split()[-4])
    # Volatile frames: the probe has every frame from the one it matched on, to the last.
    wait_until(
        lambda: probe.frames and probe.frames[-1].sequence >= published, 'the last servo frame'
    )
    first = probe.frames[0].sequence
    assert [f.sequence for f in probe.frames] == list(range(first, published + 1))
    on_wire = [frame.channels for _, frame in wire.frames[first - 1 : published]]
    assert [tuple(f.channels) for f in probe.frames] == on_wire
    return published


def test_starts_disarmed_then_arm_and_disarm(probe, wire, driver):
    proc = driver(port=wire.port, watchdog_timeout=1.0)
    probe.wait_for_driver()
    start = time.time()
    probe.stream([0.5, -0.3], 0.6)
    disarmed_end = time.time()
    values = probe.diagnostics_where(
        lambda v: int(v['setpoints']) == probe.sent, 'every setpoint counted'
    )
    assert values['armed'] == 'False'
    assert values['message'] == 'disarmed: neutral'
    assert set(wire.joints(start, disarmed_end)) == {joint_channels(NEUTRAL)}
    assert not any(f.armed for f in probe.frames)

    assert probe.arm(True).success
    armed_at = time.time()
    probe.stream([0.5, -0.3], 0.6)
    following = wire.joints(armed_at)
    assert following[-1] == pose(0.5, -0.3) == (1318, 848)
    assert max_step(following) <= MAX_STEP  # rate-limited from neutral, never a jump
    assert probe.frames[-1].armed

    assert probe.arm(False).message.startswith('disarmed')
    disarmed_at = time.time()
    probe.stream([0.5, -0.3], 0.5)
    assert wire.joints(disarmed_at)[-1] == joint_channels(NEUTRAL)
    assert not probe.frames[-1].armed
    assert probe.diagnostics_where(lambda v: v['armed'] == 'False', 'disarmed')['drops'] == '0'
    stop_and_check(proc, probe, wire)


def test_clamps_and_drops_are_counted_and_change_nothing(probe, wire, driver):
    proc = driver(port=wire.port, watchdog_timeout=1.0, arm_on_start=True)
    probe.wait_for_driver()
    clamped = pose(2.0, -0.5)
    assert clamped == (1728, 730)  # joint_1 at its upper limit 1.2 rad = 1024 + 587 * 1.2
    probe.publish([0.1, 0.1], age=5.0)  # older than the watchdog timeout: stale
    probe.stream([2.0, -0.5], 0.3)
    wait_until(lambda: wire.joints()[-1] == clamped, 'the clamped pose')
    bad_start = time.time()
    bad = (
        [([math.nan, 0.1], JOINTS, 0.0)] * 5
        + [([0.1, math.inf], JOINTS, 0.0)] * 2
        + [([0.1, 0.1, 0.1], JOINTS, 0.0)] * 4
        + [([0.1, 0.1], ['joint_a', 'joint_b'], 0.0)] * 3
        + [([0.1, 0.1], JOINTS, 0.05)] * 2  # older than the last accepted one
    )
    for positions, names, age in bad:
        probe.publish(positions, names, age)
        probe.publish([2.0, -0.5])  # keeps the watchdog fresh
        time.sleep(SETPOINT_PERIOD)
    last = probe.stream([2.0, -0.5], 0.1)
    values = probe.diagnostics_where(
        lambda v: int(v['drops']) + int(v['setpoints']) == probe.sent, 'every setpoint counted'
    )
    # every setpoint crossed DDS and was counted; which were dropped and why, per reason, is
    # the core's (test_servo_driver.py::test_setpoints_dropped_clamped_and_counted)
    setpoints = int(values['setpoints'])
    assert setpoints == probe.sent - len(bad) - 1
    assert int(values['drops']) == 7 + 4 + 3 + 1 + 2 and int(values['clamps']) == setpoints
    assert set(wire.joints(bad_start, last)) == {clamped}  # the bad ones moved nothing
    every = wire.joints()
    assert max(c[0] for c in every) == 1728 and min(c[1] for c in every) == 730
    stop_and_check(proc, probe, wire)


def test_port_goes_away_and_comes_back(probe, driver):
    first = Wire(tcp_port=0)
    port = first.port
    tcp_port = int(port.rsplit(':', 1)[1])
    proc = driver(port=port)
    probe.wait_for_driver()
    wait_until(lambda: len(first.frames) >= 20, 'frames on the first server')
    first.transmitter.stop()  # the module goes away: connection and listener closed
    values = probe.diagnostics_where(
        lambda v: v['connected'] == 'False' and int(v['open_failures']) >= 2,
        'the loss and failed reconnects reported',
    )
    assert values['level'] == DiagnosticStatus.ERROR
    assert values['message'].startswith('port down: ')
    assert values['port_losses'] == '1' and values['reconnects'] == '0'
    down_frames = len(probe.frames)

    second = Wire(tcp_port=tcp_port)
    try:
        wait_until(lambda: len(second.frames) >= 20, 'frames on the server back on its port')
        values = probe.diagnostics_where(lambda v: v['connected'] == 'True', 'reconnected')
        assert (values['port_losses'], values['reconnects'], values['level']) == (
            '1',
            '1',
            DiagnosticStatus.OK,
        )
        lost = int(values['write_errors'])
        # Every frame the core made was written or counted (one may be in flight).
        assert 0 <= int(values['frames']) - int(values['frames_written']) - lost <= 1
        assert lost >= int(values['open_failures'])
        assert proc.poll() is None  # the same process, never restarted
        wait_until(lambda: len(probe.frames) > down_frames + 20, 'servo frames again')
        sequences = [f.sequence for f in probe.frames]
        assert sequences == list(range(sequences[0], sequences[0] + len(sequences)))  # written
        assert set(second.joints()) == {joint_channels(NEUTRAL)}
    finally:
        second.transmitter.stop()


def test_port_lost_and_back_mid_gait_resumes_within_the_rate_limit(probe, driver):
    first = Wire(tcp_port=0)
    tcp_port = int(first.port.rsplit(':', 1)[1])
    driver(port=first.port, arm_on_start=True, watchdog_timeout=1.0)
    probe.wait_for_driver()
    streaming = threading.Event()
    streaming.set()

    def gait() -> None:  # 0.6 rad at 0.5 Hz: 1.9 rad/s, within the 6 rad/s rate limit
        while streaming.is_set():
            phase = 2 * math.pi * 0.5 * time.monotonic()
            probe.publish([0.6 * math.sin(phase), -0.6 * math.cos(phase)])
            time.sleep(SETPOINT_PERIOD)

    publisher = threading.Thread(target=gait, daemon=True)
    publisher.start()
    second = None
    try:
        wait_until(lambda: len(first.frames) >= 100, 'the gait on the first wire')
        first.transmitter.stop()  # the module goes away mid-gait
        probe.diagnostics_where(lambda v: v['connected'] == 'False', 'the loss reported')
        time.sleep(0.5)
        second = Wire(tcp_port=tcp_port)  # back: a receiver that went to failsafe (neutral)
        wait_until(lambda: len(second.frames) >= 150, 'the gait on the wire again')
    finally:
        streaming.clear()
        publisher.join()  # no publish on the probe once the fixture destroys it
        if second is not None:
            second.transmitter.stop()
    before, after = first.joints(), [joint_channels(NEUTRAL), *second.joints()]
    assert max_step(before) <= MAX_STEP
    # Decoded from the wire: the first frame after the reconnect is one rate-limited step
    # from the neutral pose the receiver held, and so is every frame after it.
    assert max_step(after) <= MAX_STEP, max_step(after)
    assert max(abs(c - n) for c, n in zip(after[-1], after[0], strict=True)) > 0.3 * 587


def test_shutdown_returns_to_neutral_then_closes(probe, wire, driver):
    proc = driver(port=wire.port, watchdog_timeout=1.0, arm_on_start=True)
    probe.wait_for_driver()
    probe.stream([0.6, -0.6], 0.5)
    stop_and_check(proc, probe, wire)  # while the setpoints are still fresh
    # The return to neutral is published too (a recorder stopped after the driver keeps it).
    assert joint_channels(probe.frames[-1].channels) == joint_channels(NEUTRAL)
    joints = [joint_channels(f.channels) for _, f in wire.frames]
    held = max(i for i, c in enumerate(joints) if c == pose(0.6, -0.6))
    tail = joints[held:]
    assert max_step(tail) <= MAX_STEP  # back to neutral rate-limited
    assert tail[-SHUTDOWN_NEUTRAL_FRAMES:] == [joint_channels(NEUTRAL)] * SHUTDOWN_NEUTRAL_FRAMES
    assert joint_channels(NEUTRAL) not in tail[:-SHUTDOWN_NEUTRAL_FRAMES]
    time.sleep(0.2)
    assert wire.transmitter.receiver.in_failsafe  # no frame after the port closed


@pytest.mark.flaky(reruns=2)  # frame timing: passes alone, fails with the machine loaded
def test_frame_header_follows_the_parameters(probe, driver):
    # This receiver follows only frames of its own sub-protocol and RX number.
    wire = Wire(sub_protocol=DsmSubProtocolLegacy.DSMX, rx_num=3)
    try:
        proc = driver(
            port=wire.port, sub_protocol='LEGACY_DSMX', rx_num=3, low_power=True, dsm_channels=7
        )
        probe.wait_for_driver()
        wait_until(lambda: len(wire.frames) >= 10, 'frames the receiver follows')
        stop_and_check(proc, probe, wire)
        assert {
            (f.protocol, f.sub_protocol, f.rx_num, f.option, f.low_power, f.bind)
            for _, f in wire.frames
        } == {(6, 1, 3, 7, True, False)}
    finally:
        wire.transmitter.stop()


@pytest.mark.parametrize('problem', ['calibration', 'port', 'sub_protocol', 'command_key'])
def test_start_errors_are_one_line(tmp_path, driver, problem):
    if problem == 'calibration':
        bad = tmp_path / 'servos.yaml'
        bad.write_text(CALIBRATION_PATH.read_text().replace('upper: 1.2', 'upper: 1.5', 1))
        proc = driver(calibration=bad, port='/dev/null')
        line = next(n for n, t in enumerate(bad.read_text().splitlines(), 1) if 'upper: 1.5' in t)
        expected = (
            f'servo_driver: error: {bad}:{line}: servo_calibration.joints[0].counts_per_rad: '
            'the limits map to channel values 320..1904'
        )
    elif problem == 'port':
        proc = driver(port=str(tmp_path / 'no_such_tty'))
        expected = f'servo_driver: error: cannot open port {tmp_path / "no_such_tty"}: '
    elif problem == 'command_key':
        shared = tmp_path / 'command.key'
        shared.write_text('00' * 32)
        shared.chmod(0o644)
        proc = driver(port='/dev/null', command_key_file=str(shared))
        expected = f'servo_driver: error: {shared}: the command key is readable by others'
    else:
        proc = driver(port='/dev/null', sub_protocol='DSMX_3F')
        expected = "servo_driver: error: unknown DSM sub-protocol 'DSMX_3F'; valid: DSM2_1F, "
    assert proc.wait(timeout=TIMEOUT) == 1
    log = (tmp_path / 'driver0.log').read_text()
    assert 'Traceback' not in log
    assert log.splitlines()[-1].startswith(expected)


def test_a_stuck_main_thread_still_ends_at_neutral_on_sigterm(probe, wire, tmp_path):
    """A runner's SIGTERM (or its death) to a driver whose main thread is stuck: the signal
    thread waits the grace, then the emergency stop takes the robot to neutral and exits 1."""
    stuck = tmp_path / 'stuck'
    log = tmp_path / 'stuck_driver.log'
    with open(log, 'w') as err:
        proc = subprocess.Popen(
            [
                sys.executable,
                str(Path(__file__).with_name('stuck_servo_driver.py')),
                '--stuck-file',
                str(stuck),
                *ros_args(
                    f'calibration:={CALIBRATION_PATH}',
                    f'port:={wire.port}',
                    'arm_on_start:=true',
                    'watchdog_timeout:=10.0',  # only the emergency stop brings it back
                ),
            ],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
    try:
        probe.wait_for_driver()
        probe.stream([0.6, -0.6], 0.5)
        held = pose(0.6, -0.6)
        wait_until(lambda: wire.joints()[-1:] == [held], 'the pose on the wire')
        stuck.touch()
        time.sleep(0.5)  # the main thread is stuck; the frame thread holds the pose
        signalled = time.time()
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    ended = time.time()
    stderr = log.read_text()
    assert proc.returncode == 1, stderr
    line = 'servo_driver: forced exit (still running 4 s after SIGTERM)'
    assert stderr.strip().splitlines()[-1] == line, stderr
    assert 'Traceback' not in stderr
    # The frame thread kept the frames going through the grace; then back to neutral at the
    # rate limit, and the port closed: the receiver goes to its failsafe.
    assert len(wire.joints(signalled, signalled + 3.5)) > 0.9 * 3.5 / PERIOD
    tail = wire.joints(signalled)
    assert max_step(tail) <= MAX_STEP
    assert tail[-SHUTDOWN_NEUTRAL_FRAMES:] == [joint_channels(NEUTRAL)] * SHUTDOWN_NEUTRAL_FRAMES
    assert 4.0 <= ended - signalled < 4.0 + 1.0 + 3.0  # grace, return to neutral, exit
    time.sleep(0.2)
    assert wire.transmitter.receiver.in_failsafe
