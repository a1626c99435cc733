"""The simulated-hardware process: its own configuration file (refused in one line when
bad), its announcement, NatNet on loopback (handshake, model definitions, streaming rate,
drops and occlusions), MULTI frames on its pty moving the servos (seen in the truth CSV and
on the wire), the standalone gait, and clean exits. Each test writes the process's resolved
`sim_hardware:` file itself: the driver package's format, no session file."""

import csv
import itertools
import math
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import serial
import yaml

from swimmer_driver.mocap.planar import planar_pose
from swimmer_driver.natnet.frame import Frame
from swimmer_driver.natnet.messages import Connect, RequestModelDef, ServerInfo
from swimmer_driver.natnet.model_def import ModelDefinitions
from swimmer_driver.natnet.packet import decode_packet, encode_packet
from swimmer_driver.natnet.sockets import MAX_DATAGRAM
from swimmer_driver.natnet.version import Version
from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.multi import BAUDRATE, FRAME_PERIOD, MultiFrame, encode_frame
from swimmer_driver.sim.markers import FrameDrops

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
CALIBRATION = load_calibration(CONFIG / 'servos_3link.yaml')
LOOPBACK = '127.0.0.1'
READY_TIMEOUT = 20.0  # [s] imports and start-up
EXIT_TIMEOUT = 5.0  # [s] from SIGTERM to exit
START_POSE = (2.0, 0.755, 0.0)  # the start pose [m, m, rad]: the pool's centre
EXACT_SERVO = {'neutral': 1024.0, 'counts_per_rad': 587.0, 'sign': 1, 'backlash': 0.0}
SETTINGS = {  # the 3-link simulated session's pool: the model's water, an exact rig
    'preset': 'perfect',
    'pool_delta': 0.05,
    'natnet_version': '4.1',
    'mocap_rate': 100.0,
    'start_pose': list(START_POSE),
    'rig': {
        'servos': {
            'joint_1': {'channel': 0, **EXACT_SERVO},
            'joint_2': {'channel': 1, **EXACT_SERVO},
        },
        'receiver': {'rx_num': 0, 'telemetry': True},
    },
}
GAIT = {  # the paper's run
    'family': 'harmonic_3link',
    'amplitude': 0.78,
    'phase': 0.25,
    'offset': 0.0,
    'frequency': 0.25,
    'ramp_cycles': 1,
    'cycles': 10,
}


def sim_config(directory: Path, settings=(), gait=(), **section) -> Path:
    """The process's file in `directory`: the 3-link robot's files, SETTINGS and GAIT with
    `settings` and `gait` over them, and any other key of the section."""
    document = {
        'robot': str(CONFIG / 'robot_3link.yaml'),
        'servos': str(CONFIG / 'servos_3link.yaml'),
        'mocap': str(CONFIG / 'mocap_3link.yaml'),
        'settings': {**SETTINGS, **dict(settings)},
        'gait': {**GAIT, **dict(gait)},
        **section,
    }
    path = directory / 'sim_hardware.yaml'
    path.write_text(yaml.safe_dump({'sim_hardware': document}))
    return path


def command(*args: str) -> list[str]:
    return [sys.executable, '-m', 'swimmer_driver.sim.hardware_main', *args]


class SimProcess:
    """sim_hardware as a child process: its announced endpoints, then SIGTERM on exit."""

    def __init__(self, config: Path, *args: str) -> None:
        self.process = subprocess.Popen(
            command('--config', str(config), *args),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=os.environ.copy(),
        )
        self._lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()
        try:
            self.announced = [self._line() for _ in range(3)]
        except BaseException:
            self.process.kill()
            self.process.communicate()
            raise
        self.serial = self.announced[0].split()[1]
        self.natnet = (self.announced[1].split()[1], int(self.announced[1].split()[2]))

    def _pump(self) -> None:
        for line in self.process.stdout:
            self._lines.put(line.rstrip('\n'))

    def _line(self) -> str:
        try:
            return self._lines.get(timeout=READY_TIMEOUT)
        except queue.Empty:
            raise AssertionError(
                f'sim_hardware announced nothing: '
                f'{self.process.stderr.read() if self.process.poll() else ""}'
            ) from None

    def terminate(self) -> tuple[int, str]:
        """SIGTERM, then the exit code and stderr."""
        self.process.send_signal(signal.SIGTERM)
        try:
            _, err = self.process.communicate(timeout=EXIT_TIMEOUT)
        finally:
            if self.process.poll() is None:
                self.process.kill()
                self.process.communicate()
        return self.process.returncode, err

    def __enter__(self) -> 'SimProcess':
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.communicate()


class Client:
    """A bare NatNet unicast client on loopback: requests, and frames with arrival times."""

    def __init__(self, server: tuple[str, int], version: Version) -> None:
        self.server, self.version = server, version
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.frames: list[tuple[float, Frame]] = []

    def request(self, message, answer_type):
        self.sock.sendto(encode_packet(message, self.version), self.server)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            reply = self._receive(deadline)
            if isinstance(reply, answer_type):
                return reply
        raise AssertionError(f'no {answer_type.__name__} from the server')

    def _receive(self, deadline: float):
        self.sock.settimeout(max(1e-3, deadline - time.monotonic()))
        try:
            data = self.sock.recv(MAX_DATAGRAM)
        except TimeoutError:
            return None
        message = decode_packet(data, self.version)
        if isinstance(message, Frame):
            self.frames.append((time.monotonic(), message))
        return message

    def collect(self, duration: float) -> None:
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self._receive(deadline)

    def close(self) -> None:
        self.sock.close()


def truth_rows(path: Path) -> list[dict[str, float]]:
    with path.open() as f:
        return [{key: float(value) for key, value in row.items()} for row in csv.DictReader(f)]


def link_angles(frame: Frame) -> np.ndarray:
    """Joint angles from the streamed link poses: theta_j = beta_{j+1} - beta_j."""
    yaws = [planar_pose(body.position, body.orientation, 'y').yaw for body in frame.rigid_bodies]
    return np.diff(np.unwrap(yaws))


def quantised(angles) -> np.ndarray:
    """Angles as the servos receive them through the calibration's channel values."""
    return CALIBRATION.channels_to_angles(CALIBRATION.angles_to_channels(angles).channels)


def test_help_prints_the_usage_and_exits_0():
    done = subprocess.run(command('--help'), capture_output=True, text=True, timeout=30)
    assert done.returncode == 0
    assert '--config' in done.stdout and '--gait-standalone' in done.stdout


@pytest.mark.parametrize(
    'change, message',
    [
        ({'settings': {**SETTINGS, 'mocap_rate': 1000}}, 'sim_hardware.settings.mocap_rate'),
        ({'settings': {**SETTINGS, 'natnet_version': '2.0'}}, 'natnet_version'),
        ({'settings': {**SETTINGS, 'pool_dleta': 0.1}}, 'sim_hardware.settings.pool_dleta'),
        ({'robot': 'missing.yaml'}, 'missing.yaml'),
        ({'natnet_port': 70000}, 'sim_hardware.natnet_port'),
    ],
)
def test_a_bad_configuration_is_refused_with_a_clear_message(tmp_path, change, message):
    done = subprocess.run(
        command('--config', str(sim_config(tmp_path, **change))),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 2
    assert message in done.stderr and done.stdout == ''
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_session_file_is_not_its_configuration():
    """The process reads only its own format: a session description is refused."""
    session = CONFIG / 'session_sim_3link.yaml'
    done = subprocess.run(command('--config', str(session)), capture_output=True, text=True)
    assert done.returncode == 2 and done.stdout == ''
    assert 'sim_hardware: missing' in done.stderr


def test_streams_natnet_at_the_rate_and_follows_multi_frames_on_its_pty(tmp_path):
    truth = tmp_path / 'truth.csv'
    config = sim_config(tmp_path, {'mocap_rate': 120.0})
    with SimProcess(config, '--truth', str(truth)) as sim:
        assert sim.announced[0].startswith('SERIAL /dev/pts/')
        assert sim.announced[1].startswith(f'NATNET {LOOPBACK} ')
        assert sim.announced[2] == 'READY'
        client = Client(sim.natnet, Version(4, 1))
        try:
            info = client.request(Connect(), ServerInfo)
            assert info.natnet_version == Version(4, 1) and not info.multicast
            definitions = client.request(RequestModelDef(), ModelDefinitions)
            assert definitions.rigid_body_ids() == {'link_1': 1, 'link_2': 2, 'link_3': 3}
            assert all(len(body.markers) == 3 for body in definitions.rigid_bodies)
            client.frames.clear()
            client.collect(2.0)
            still = client.frames
            client.frames = []
            target = quantised([0.5, -0.3])
            frame = encode_frame(MultiFrame(CALIBRATION.angles_to_channels([0.5, -0.3]).channels))
            with serial.serial_for_url(
                sim.serial,
                baudrate=BAUDRATE,
                parity=serial.PARITY_EVEN,
                stopbits=serial.STOPBITS_TWO,
            ) as port:
                for _ in range(60):
                    port.write(frame)
                    time.sleep(FRAME_PERIOD)
                holding = truth_rows(truth)[-1]  # read while the frames still hold the pose
            client.collect(0.05)
            bent = client.frames
        finally:
            client.close()
        time.sleep(0.4)  # the receiver's failsafe (0.1 s) and the servos' return to neutral
        code, err = sim.terminate()
    assert code == 0 and 'natnet_frames=' in err
    # 120 Hz within 2 % over 2 s, consecutive frame numbers, Motive timestamps 1/120 s apart
    arrivals = np.array([arrival for arrival, _ in still])
    numbers = np.array([f.frame_number for _, f in still])
    rate = (len(still) - 1) / (arrivals[-1] - arrivals[0])
    assert rate == pytest.approx(120.0, rel=0.02)
    assert np.all(np.diff(numbers) == 1)
    np.testing.assert_allclose(np.diff([f.timestamp for _, f in still]), 1 / 120, atol=1e-9)
    # at rest, straight, at the session's start pose
    middle = still[-1][1].rigid_bodies[1]
    assert middle.tracking_valid
    np.testing.assert_allclose(
        planar_pose(middle.position, middle.orientation, 'y'), START_POSE, atol=1e-6
    )
    # the servos took the commanded pose: in the truth and on the wire
    np.testing.assert_allclose(
        [holding['theta_joint_1'], holding['theta_joint_2']], target, atol=0.006
    )  # the servo's deadband
    np.testing.assert_allclose(link_angles(bent[-1][1]), target, atol=0.006)
    rows = {int(row['frame']): row for row in truth_rows(truth)}
    assert all(rows[f.frame_number]['theta_joint_1'] == 0.0 for _, f in still)
    for _, streamed in bent:
        row = rows[streamed.frame_number]
        for index, body in enumerate(streamed.rigid_bodies):
            pose = planar_pose(body.position, body.orientation, 'y')
            np.testing.assert_allclose(
                [
                    pose.x,
                    pose.y,
                    math.remainder(pose.yaw - row[f'link_{index + 1}_beta'], 2 * math.pi),
                ],
                [row[f'link_{index + 1}_x'], row[f'link_{index + 1}_y'], 0.0],
                atol=1e-5,
            )
    # bending from straight moves the body; frames stopping puts the servos in failsafe
    assert abs(holding['beta']) > 1e-3
    assert abs(truth_rows(truth)[-1]['theta_joint_1']) < 0.1


@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
def test_drops_frames_and_occludes_links_on_a_natnet_3_1_stream(tmp_path):
    settings = {
        'natnet_version': '3.1',
        'mocap_rate': 360.0,
        'drop_rate': 0.1,
        'occlusion_rate': 0.1,
        'occlusion_duration': 0.01,
        'marker_noise': 0.0005,
    }
    with SimProcess(sim_config(tmp_path, settings)) as sim:
        client = Client(sim.natnet, Version(3, 1))
        try:
            assert client.request(Connect(), ServerInfo).natnet_version == Version(3, 1)
            client.frames.clear()
            client.collect(1.5)
        finally:
            client.close()
        code, _ = sim.terminate()
    assert code == 0
    frames = [frame for _, frame in client.frames]
    numbers = [frame.frame_number for frame in frames]
    drops = FrameDrops(0.1, seed=0)
    expected = [n for n in range(numbers[0], numbers[-1] + 1) if n not in drops]
    assert numbers == expected and len(expected) < 0.95 * (numbers[-1] - numbers[0] + 1)
    first = frames[0]
    assert (numbers[-1] - numbers[0]) / (frames[-1].timestamp - first.timestamp) == pytest.approx(
        360.0, rel=1e-6
    )
    untracked = 0
    for previous, frame in itertools.pairwise(frames):
        for before, body in zip(previous.rigid_bodies, frame.rigid_bodies, strict=True):
            if not body.tracking_valid:  # the last tracked pose, repeated
                untracked += 1
                assert body.position == before.position and body.mean_error == 0.0
            else:
                assert 0.0 < body.mean_error < 0.005
    assert 0.03 < untracked / (3 * (len(frames) - 1)) < 0.2


@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
def test_standalone_gait_drives_the_servos_without_a_driver(tmp_path):
    truth = tmp_path / 'truth.csv'
    config = sim_config(tmp_path, gait={'frequency': 1.0, 'ramp_cycles': 1, 'cycles': 0})
    with SimProcess(config, '--truth', str(truth), '--gait-standalone') as sim:
        time.sleep(3.0)  # a 1-cycle ramp in, then the gait at full amplitude
        code, err = sim.terminate()
    assert code == 0 and 'multi_frames=0' in err
    rows = truth_rows(truth)
    t = np.array([row['t'] for row in rows])
    theta = np.array([[row['theta_joint_1'], row['theta_joint_2']] for row in rows])
    last = t > t[-1] - 1.0  # the last full cycle at 1 Hz
    harmonic = (theta[last] * np.exp(-2j * math.pi * t[last])[:, None]).mean(axis=0)
    np.testing.assert_allclose(2 * np.abs(harmonic), 0.78, atol=0.03)  # eps, less servo lag
    assert np.angle(harmonic[1] / harmonic[0]) == pytest.approx(0.25, abs=0.02)  # phi


@pytest.fixture
def small_disk(tmp_path):
    """A 32 kB tmpfs of the test's own (root only), unmounted afterwards."""
    disk = tmp_path / 'disk'
    disk.mkdir()
    mounted = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', 'size=32k', 'tmpfs', str(disk)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here: {mounted.stderr.strip()}')
    try:
        yield disk
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=True)


def test_a_full_disk_is_one_line_and_exit_1_while_the_frames_go_on(tmp_path, small_disk):
    config = sim_config(tmp_path, gait={'frequency': 1.0, 'cycles': 0})
    truth, wire = small_disk / 'truth.csv', small_disk / 'wire.csv'
    with SimProcess(config, '--truth', str(truth), '--wire', str(wire), '--gait-standalone') as sim:
        deadline = time.monotonic() + 30.0
        while shutil.disk_usage(small_disk).free > 0 and time.monotonic() < deadline:
            time.sleep(0.2)  # about 20 kB of truth a second
        time.sleep(1.0)  # frames past the full disk
        code, err = sim.terminate()
    assert code == 1, err
    assert 'Traceback' not in err, err
    refused = [line for line in err.splitlines() if 'No space left on device' in line]
    assert refused == [
        f'sim_hardware: cannot write {truth}: No space left on device; its rows stop there'
    ], err
    counters = err.splitlines()[-1]  # the frames went on: none lost to the pose source
    assert 'pose_errors=0' in counters and int(counters.split('natnet_frames=')[1].split()[0]) > 0
