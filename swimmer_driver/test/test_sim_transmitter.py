"""Simulated transmitter and servos: the receiver state machine and servo model with explicit
times, then the whole thing through a real pty, over TCP on 127.0.0.1, and as a CLI process."""

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ros_probe import wait_until

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.multi import (
    DsmSubProtocol,
    DsmSubProtocolLegacy,
    MultiFrame,
    encode_frame,
)
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_driver.sim.servos import (
    HS5685MH_MAX_RATE,
    ServoBank,
    ServoErrors,
    ServoParams,
    evolve,
)
from swimmer_driver.sim.transmitter import FailsafeMode, SimReceiver, SimTransmitter

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
CALIBRATION = load_calibration(CONFIG / 'servos_3link.yaml')
PARAMS = ServoParams(max_rate=6.0, time_constant=0.03, deadband=0.005)
WAIT = 3.0  # [s] longest wait for the transmitter thread in the real-time tests


def pose_frame(angles, **fields) -> MultiFrame:
    return MultiFrame(CALIBRATION.angles_to_channels(angles).channels, **fields)


# --- servo model -------------------------------------------------------------------------


def test_step_is_a_ramp_at_max_rate_then_a_first_order_approach():
    start, step = np.zeros(1), np.ones(1)
    band = PARAMS.max_rate * PARAMS.time_constant  # 0.18 rad: the lag takes over here
    ramp_time = (1.0 - band) / PARAMS.max_rate
    for t in (0.01, 0.05, 0.1, ramp_time):
        assert evolve(start, step, t, PARAMS)[0] == pytest.approx(6.0 * t)
    for extra in (0.01, 0.03, 0.06):
        expected = 1.0 - band * math.exp(-extra / PARAMS.time_constant)
        assert evolve(start, step, ramp_time + extra, PARAMS)[0] == pytest.approx(expected)
    final = evolve(start, step, 10.0, PARAMS)[0]
    assert final == pytest.approx(1.0 - PARAMS.deadband)  # the motor stops in the deadband
    times = np.linspace(0.0, 1.0, 201)
    angles = np.array([evolve(start, step, t, PARAMS)[0] for t in times])
    assert np.all(np.diff(angles) <= PARAMS.max_rate * np.diff(times) + 1e-12)
    assert np.all(np.diff(angles) >= 0.0)


def test_small_commands_inside_the_deadband_do_not_move():
    assert evolve(np.array([0.2]), np.array([0.204]), 1.0, PARAMS)[0] == 0.2
    assert evolve(np.array([0.2]), np.array([0.19]), 1.0, PARAMS)[0] == pytest.approx(0.195)


def test_closed_form_is_independent_of_the_step():
    start, command = np.array([0.8, -0.3]), np.array([-0.9, 0.05])
    one = evolve(start, command, 0.37, PARAMS)
    many = start
    for _ in range(37):
        many = evolve(many, command, 0.01, PARAMS)
    np.testing.assert_allclose(many, one, atol=1e-12)


def test_an_imperfect_servo_reaches_scale_times_command_plus_offset_at_its_loaded_rate():
    errors = ServoErrors((0.03, -0.02), (1.05, 0.97), (0.0, 0.0), (3.0, 5.0))
    now = [0.0]
    bank = ServoBank(['a', 'b'], PARAMS, errors=errors, clock=lambda: now[0])
    bank.command([0.5, -0.6], t=0.0)
    # ramps at each servo's own loaded rate, not the model's 6 rad/s
    np.testing.assert_allclose(bank.angles(0.05), [3.0 * 0.05, -5.0 * 0.05], atol=1e-12)
    settled = bank.angles(5.0)
    targets = np.array([1.05 * 0.5 + 0.03, 0.97 * -0.6 - 0.02])
    np.testing.assert_allclose(settled, targets, atol=PARAMS.deadband + 1e-12)
    assert bank.sample(5.0).commands.tolist() == [0.5, -0.6]  # what was asked


def test_backlash_leaves_the_output_where_the_motor_last_pushed_it():
    play = 0.02
    errors = ServoErrors((0.0,), (1.0,), (play,))
    bank = ServoBank(['a'], ServoParams(6.0, 0.03, 0.0), errors=errors, clock=lambda: 0.0)
    bank.command([0.3], t=0.0)
    up = bank.angles(2.0)[0]
    assert up == pytest.approx(0.3 - play / 2, abs=1e-9)  # trails the motor by half the play
    bank.command([0.29], t=2.0)  # back by less than the play: the output does not move
    assert bank.angles(4.0)[0] == pytest.approx(up, abs=1e-12)
    bank.command([0.0], t=4.0)  # back by more: pushed from the other side
    assert bank.angles(6.0)[0] == pytest.approx(play / 2, abs=1e-9)
    times = np.linspace(4.0, 6.0, 401)
    path = np.array([bank.angles(t)[0] for t in times])
    assert np.all(np.diff(path) <= 1e-15)  # monotone, never ahead of the motor


def test_servo_imperfections_need_one_value_per_servo():
    with pytest.raises(ValueError, match='scale must be 2'):
        ServoErrors((0.0, 0.0), (1.0,), (0.0, 0.0))
    with pytest.raises(ValueError, match='need imperfections for 3 servos'):
        ServoBank(['a', 'b', 'c'], errors=ServoErrors.none(2))


def test_default_rate_is_the_hs5685mh():
    assert math.isclose(HS5685MH_MAX_RATE, math.radians(60) / 0.17)


def test_servo_bank_history_and_csv(tmp_path):
    bank = ServoBank(('a', 'b'), PARAMS, clock=lambda: 0.0, history_csv=tmp_path / 'h.csv')
    bank.command([0.6, -0.6], t=1.0)
    bank.command([0.0, 0.0], t=1.05)
    at_1_05 = 0.3  # 50 ms at 6 rad/s, still ramping
    np.testing.assert_allclose(bank.angles(1.05), [at_1_05, -at_1_05])
    np.testing.assert_allclose(bank.angles(1.02), [0.12, -0.12])  # a query into the past
    np.testing.assert_allclose(bank.angles(1.06), [at_1_05 - 0.06, -at_1_05 + 0.06])
    sample = bank.sample(0.5)
    assert (sample.t, list(sample.angles), list(sample.commands)) == (0.5, [0, 0], [0, 0])
    with pytest.raises(ValueError, match='precedes'):
        bank.angles(-1.0)
    with pytest.raises(ValueError):
        bank.command([0.1, float('nan')], t=2.0)
    bank.close()
    rows = list(csv.reader((tmp_path / 'h.csv').open()))
    assert rows[0] == ['t', 'angle_a', 'angle_b', 'command_a', 'command_b']
    assert [float(x) for x in rows[2]] == pytest.approx([1.05, 0.3, -0.3, 0.0, 0.0])


# --- receiver state machine ----------------------------------------------------------------


def make_receiver(failsafe=FailsafeMode.NEUTRAL, frames=None):
    servos = ServoBank(CALIBRATION.names, PARAMS, clock=lambda: 0.0)
    on_frame = None if frames is None else (lambda frame, t: frames.append((frame, t)))
    return SimReceiver(CALIBRATION, servos, failsafe=failsafe, on_frame=on_frame)


def test_receiver_commands_servos_through_the_calibration():
    frames = []
    receiver = make_receiver(frames=frames)
    frame = pose_frame([0.5, -0.25])
    assert receiver.feed(encode_frame(frame), now=1.0) == [frame]
    expected = [(c - 1024) / 587.0 for c in frame.channels[:2]]
    np.testing.assert_allclose(receiver.servos.sample(1.0).commands, expected)
    assert frames == [(frame, 1.0)]


def test_receiver_failsafe_after_100_ms_neutral():
    receiver = make_receiver()
    receiver.feed(encode_frame(pose_frame([0.5, 0.5])), now=1.0)
    receiver.feed(encode_frame(pose_frame([0.6, 0.6])), now=1.011)
    assert not receiver.poll(1.011 + 0.0999)
    assert receiver.poll(1.011 + 0.1)
    assert receiver.failsafe_since == pytest.approx(1.111)
    np.testing.assert_allclose(receiver.servos.sample(1.2).commands, [0.0, 0.0])
    assert receiver.poll(5.0) and receiver.counters.failsafes == 1
    receiver.feed(encode_frame(pose_frame([0.2, 0.2])), now=5.0)  # frames again: follow
    assert not receiver.in_failsafe
    np.testing.assert_allclose(receiver.servos.sample(5.0).commands, [0.2, 0.2], atol=1e-3)


def test_receiver_failsafe_hold_keeps_the_last_command():
    receiver = make_receiver(FailsafeMode.HOLD)
    receiver.feed(encode_frame(pose_frame([0.5, -0.5])), now=1.0)
    assert receiver.poll(1.2)
    np.testing.assert_allclose(receiver.servos.sample(1.5).commands, [0.5, -0.5], atol=1e-3)


@pytest.mark.parametrize(
    'fields',
    [
        {'bind': True},
        {'rx_num': 1},
        {'protocol': 7},
        {'sub_protocol': DsmSubProtocol.DSM2_2F},
        {'sub_protocol': DsmSubProtocolLegacy.DSMX},  # old numbering: 1 is DSM2_2F now
    ],
)
def test_receiver_ignores_frames_for_other_receivers(fields):
    receiver = make_receiver()
    assert receiver.feed(encode_frame(pose_frame([0.5, 0.5], **fields)), now=1.0) == []
    assert (receiver.counters.ignored, receiver.counters.frames) == (1, 0)
    assert not receiver.poll(2.0)  # no signal ever: nothing to fail from


def test_receiver_follows_auto_sub_protocol():
    receiver = make_receiver()
    frame = pose_frame([0.1, 0.1], sub_protocol=DsmSubProtocol.AUTO)
    assert receiver.feed(encode_frame(frame), now=1.0) == [frame]


# --- through real ports ----------------------------------------------------------------------


def distinct_frames(count):
    """Frames covering the whole 0..2047 range on every channel, 0x55 bytes included."""
    rng = np.random.default_rng(7)
    return [MultiFrame(tuple(int(v) for v in rng.integers(0, 2048, 16))) for _ in range(count)]


@pytest.mark.parametrize('tcp_port', [None, 0], ids=['pty', 'tcp'])
def test_channels_arrive_exactly(tcp_port):
    received = []
    sim = SimTransmitter(CALIBRATION, tcp_port=tcp_port, on_frame=lambda f, t: received.append(f))
    port = sim.start()
    try:
        assert port.startswith('/dev/pts/' if tcp_port is None else 'socket://127.0.0.1:')
        sent = distinct_frames(50)
        with SerialLink(port) as link:
            for frame in sent:
                assert link.write(encode_frame(frame))
            wait_until(lambda: len(received) == len(sent), 'every frame received', WAIT, 0.002)
        assert received == sent
        assert sim.receiver.decoder.skipped_bytes == 0
    finally:
        sim.stop()


def test_failsafe_and_servo_motion_through_a_pty():
    arrivals = []
    sim = SimTransmitter(CALIBRATION, servo_params=PARAMS, on_frame=lambda f, t: arrivals.append(t))
    port = sim.start()
    receiver = sim.receiver
    try:
        with SerialLink(port) as link:
            step = encode_frame(pose_frame([0.8, -0.8]))
            for _ in range(20):  # 220 ms of frames every 11 ms: never in failsafe
                assert link.write(step)
                time.sleep(0.011)
                assert not receiver.in_failsafe
            wait_until(lambda: receiver.counters.frames == 20, '20 frames', WAIT, 0.002)
            wait_until(lambda: receiver.in_failsafe, 'the failsafe', WAIT, 0.002)
        gap = receiver.failsafe_since - receiver.last_frame_time
        assert 0.1 <= gap < 0.1 + 0.05
        t0 = arrivals[0]  # the step: the first frame's arrival
        target = CALIBRATION.joints[0].to_angle(CALIBRATION.joints[0].to_channel(0.8)[0])
        for dt in (0.02, 0.06, 0.1):
            angle = sim.servos.angles(t0 + dt)[0]
            assert 0.0 < angle <= PARAMS.max_rate * dt + 1e-9
        assert sim.servos.angles(receiver.failsafe_since)[0] == pytest.approx(
            target - PARAMS.deadband, abs=0.02
        )
        back = sim.servos.angles(receiver.failsafe_since + 0.5)  # neutral failsafe
        np.testing.assert_allclose(back, [PARAMS.deadband, -PARAMS.deadband], atol=1e-6)
    finally:
        sim.stop()


def _rows(path):
    with path.open() as f:
        reader = csv.reader(f)
        next(reader)
        for row in reader:
            yield [float(x) for x in row]


def test_cli_prints_port_and_exits_cleanly_on_sigterm(tmp_path):
    log = tmp_path / 'servos.csv'
    link_path = tmp_path / 'tx'
    process = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'swimmer_driver.sim.transmitter_main',
            '--calibration',
            str(CONFIG / 'servos_5link.yaml'),
            '--log',
            str(log),
            '--link',
            str(link_path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ.copy(),
    )
    try:
        first = process.stdout.readline().split()
        assert first[0] == 'PORT' and first[1].startswith('/dev/pts/')
        assert os.readlink(link_path) == first[1]
        with SerialLink(str(link_path)) as link:
            for _ in range(5):
                assert link.write(encode_frame(MultiFrame((1100,) * 16)))
                time.sleep(0.011)
        time.sleep(0.05)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=WAIT)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0
    assert 'frames=5 ' in err
    assert not link_path.exists()
    rows = list(_rows(log))
    assert len(rows) >= 5
    assert rows[0][5:9] == pytest.approx([(1100 - 1024) / 587.0] * 4, abs=1e-6)


def test_cli_rejects_a_bad_calibration(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('servo_calibration: {}\n')
    result = subprocess.run(
        [sys.executable, '-m', 'swimmer_driver.sim.transmitter_main', '--calibration', str(bad)],
        capture_output=True,
        text=True,
        timeout=WAIT,
        env=os.environ.copy(),
    )
    assert result.returncode == 2
    assert f'{bad}:1: servo_calibration.joints: missing' in result.stderr
    assert result.stdout == ''
