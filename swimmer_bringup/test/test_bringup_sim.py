"""Bring-up on the simulated rig, end to end over its real pty and NatNet/UDP: binding,
the preflight on the shipped configs and on each injected fault, and the calibration
recovering the rig's truth (hardware.sim.rig, which the code under test never reads)."""

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from swimmer_bringup.bind import bind
from swimmer_bringup.bringup.lab import open_lab
from swimmer_bringup.bringup.rig_io import FrameStreamer
from swimmer_bringup.preflight import preflight, run_preflight
from swimmer_bringup.session.description import load
from swimmer_bringup.session.preflight_results import first_failure, read_results
from swimmer_bringup.session.sim_hardware import sim_setup_of
from swimmer_driver.servo.bind_sequence import BindPlan
from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_driver.sim.pool import SimulatedPool
from swimmer_driver.sim.rig import RigSettings, RigWiring
from swimmer_driver.sim.servos import ServoBank
from swimmer_driver.sim.settings import pool_settings, servo_errors
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import validate
from swimmer_model.gait_generator.schedule import GaitSchedule
from swimmer_model.physics import se2

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SIM_3 = CONFIG / 'session_sim_3link.yaml'
SIM_5 = CONFIG / 'session_sim_5link.yaml'
REAL_3 = CONFIG / 'session_real_3link.yaml'
SERVO = 'hardware.sim.rig.servos'


def run(path, *overrides):
    lines = []
    results = preflight(path, overrides, log=lines.append)
    return {r.name: r for r in results}, lines


def failed(results):
    return [r for r in results.values() if r.ok is False]


@pytest.mark.parametrize('session', [SIM_3, SIM_5], ids=['3link', '5link'])
def test_preflight_passes_on_the_shipped_configs(session):
    results, lines = run(session)
    assert [r.ok for r in results.values()] == [True] * 6, lines
    assert results['natnet'].figures['rate'] == pytest.approx(100.0, rel=0.05)


FAULTS = {
    'missing rigid body': (
        [
            'hardware.sim.rig.rigid_bodies=[{link: 0, name: link_1, id: 1}, '
            '{link: 1, name: link_2, id: 2}]'
        ],
        'rigid bodies',
        "rigid body 'link_3' (link 2) of mocap_3link.yaml is not defined in Motive",
    ),
    'wrong up axis': (['hardware.sim.rig.motive_up_axis=z'], 'up axis', 'off the water plane'),
    'swapped channels': (
        [
            f'{SERVO}.joint_1={{channel: 1, neutral: 1024, counts_per_rad: 587}}',
            f'{SERVO}.joint_2={{channel: 0, neutral: 1024, counts_per_rad: 587}}',
        ],
        'joints',
        'commanding joint_1 moved joint_2 (+0.09',
    ),
    'sign-flipped servo': (
        [f'{SERVO}.joint_2={{channel: 1, neutral: 1024, counts_per_rad: 587, sign: -1}}'],
        'joints',
        'joint_2 moved -0.09',
    ),
    'touching a wall': (
        ['hardware.sim.start_pose=[0.45, 0.755, 0.0]'],
        'outline',
        'within 0.1 m of the x_min wall',
    ),
}


@pytest.mark.parametrize('fault', list(FAULTS))
def test_preflight_fails_with_the_right_line(fault):
    overrides, check, text = FAULTS[fault]
    results, lines = run(SIM_3, *overrides)
    bad = failed(results)
    assert [r.name for r in bad] == [check], lines
    assert text in bad[0].line, bad[0].line
    if check != 'joints':  # what could not be checked after it is said, not guessed
        assert all(r.ok is None for r in list(results.values())[-1:]), lines


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


@pytest.mark.parametrize('right_port', [True, False], ids=['right port', 'wrong port'])
def test_real_session_against_the_simulated_lab_natnet_port(right_port):
    """A real-hardware session pointed at a running simulated lab: passes with the lab's
    NatNet port, fails the NatNet check (and checks nothing after it) with another."""
    with open_lab(SIM_3) as lab:
        port = lab.endpoints.natnet.command_port if right_port else free_udp_port()
        results, lines = run(
            REAL_3,
            f'hardware.serial_port={lab.endpoints.serial_port}',
            'hardware.natnet_server=127.0.0.1',
            'hardware.natnet_local=127.0.0.1',
            "hardware.natnet_multicast=''",
            f'hardware.natnet_command_port={port}',
        )
    if right_port:
        assert not failed(results), lines
        return
    assert [r.name for r in failed(results)] == ['natnet'], lines
    assert f'Motive at 127.0.0.1:{port} did not answer' in results['natnet'].line
    assert [r.ok for r in results.values()][2:] == [None] * 4


def test_preflight_cli_exits_non_zero_and_leaves_the_robot_at_neutral(tmp_path):
    overrides = FAULTS['sign-flipped servo'][0]
    with open_lab(SIM_3, overrides) as lab:
        results = run_preflight(lab, lab.session.preflight, log=lambda _: None)
        servos = lab.sim.transmitter.servos
        time.sleep(0.3)
        sample = servos.sample()
    assert any(r.ok is False for r in results)
    assert np.allclose(sample.commands, 0.0) and np.allclose(sample.angles, 0.0, atol=0.006)
    output = tmp_path / 'preflight.yaml'
    done = subprocess.run(
        [sys.executable, '-m', 'swimmer_bringup.preflight', str(SIM_3), '--output', str(output)]
        + [f'--set={o}' for o in overrides],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 1, done.stdout + done.stderr
    assert 'FAIL joints: joint_2 moved' in done.stdout and 'Traceback' not in done.stderr
    written = yaml.safe_load(output.read_text())['preflight']
    assert [c['check'] for c in written if c['ok'] is False] == ['joints']


def test_preflight_cli_against_a_running_simulated_lab(tmp_path):
    """--serial and --natnet-port: the checks run against that lab (here a faulty one: the
    session's own lab would pass), none is started; the one without the other is refused."""
    output = tmp_path / 'preflight.yaml'
    command = [sys.executable, '-m', 'swimmer_bringup.preflight', str(SIM_3)]
    with open_lab(SIM_3, FAULTS['sign-flipped servo'][0]) as lab:
        running = ['--serial', lab.endpoints.serial_port]
        running += ['--natnet-port', str(lab.endpoints.natnet.command_port)]
        done = subprocess.run(
            [*command, '--output', str(output), *running],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert done.returncode == 1, done.stdout + done.stderr
    failure = first_failure(read_results(output))
    assert failure.name == 'joints' and failure.line.startswith('joint_2 moved'), done.stdout
    half = subprocess.run([*command, *running[:2]], capture_output=True, text=True, timeout=60)
    assert half.returncode == 2 and '--serial and --natnet-port go together' in half.stderr


def test_binding_makes_an_unbound_receiver_follow():
    unbound = 'hardware.sim.rig.receiver={rx_num: null, telemetry: true}'
    with open_lab(SIM_3, [unbound]) as lab:
        receiver = lab.sim.transmitter.receiver
        results, lines = run(SIM_3, unbound)  # its own lab: an unbound receiver
        assert results['joints'].ok is False and 'did not move' in results['joints'].line
        lines = []
        assert bind(lab, BindPlan(window=1.0, listen=0.5), log=lines.append), lines
        assert receiver.rx_num == 0 and 'answered' in ' '.join(lines)
        link = SerialLink(lab.endpoints.serial_port)
        assert link.open()
        streamer = FrameStreamer(link, lab.frame_template())
        streamer.start()
        streamer.hold(lab.calibration.angles_to_channels([0.2, -0.1]).channels)
        time.sleep(0.5)
        angles = lab.sim.transmitter.servos.angles()
        streamer.hold(lab.calibration.neutral_channels())
        time.sleep(0.2)
        streamer.stop()
        link.close()
    assert angles == pytest.approx([0.2, -0.1], abs=0.01)


@pytest.mark.parametrize('rx_num, bound', [(None, True), (3, False)], ids=['unbound', 'other'])
def test_bind_without_telemetry_is_confirmed_by_the_mocap(rx_num, bound):
    receiver = f'hardware.sim.rig.receiver={{rx_num: {"null" if rx_num is None else rx_num}, '
    receiver += 'telemetry: false}'
    with open_lab(SIM_3, [receiver]) as lab:
        lines = []
        assert bind(lab, BindPlan(window=0.5, listen=0.3), log=lines.append) is bound, lines
    assert 'no telemetry' in lines[1]
    assert ('bound: joint_1 moved' if bound else 'not bound: joint_1 moved') in lines[-1]


RIG_ERRORS = [
    # joint_1's servo is on channel 1 and joint_2's on channel 0 (the file says the reverse)
    f'{SERVO}.joint_1={{channel: 1, neutral: 1054.3, counts_per_rad: 563.5, backlash: 0.02}}',
    f'{SERVO}.joint_2={{channel: 0, neutral: 1001.6, counts_per_rad: 604.6, sign: -1}}',
    'hardware.sim.marker_noise=0.0002',
]


def per_cycle_motion(session_path, overrides, calibration, cycles=4):
    """Net body motion (dx, dy, dbeta) per steady gait cycle of the session's gait sent
    through `calibration` as channel values to the rig (its servos and pool, on a
    simulated clock)."""
    sim = sim_setup_of(load(session_path, overrides))
    wiring = RigWiring(sim.rig, calibration)
    robot = load_robot(CONFIG / 'robot_3link.yaml')
    errors = wiring.with_backlash(servo_errors(sim.settings, robot.swimmer.n_joints))
    servos = ServoBank(calibration.names, errors=errors, clock=lambda: 0.0)
    pool = SimulatedPool(
        robot.swimmer,
        servos.angles,
        0.0,
        sim.settings.start_pose,
        pool_settings(sim.settings, robot.swimmer, sim.pool),
        log=lambda _: None,
    )
    spec = sim.gait.spec()
    schedule = GaitSchedule(robot)
    schedule.start(spec)
    starts = (spec.ramp_cycles + np.arange(cycles + 1)) / spec.frequency
    poses, t, k = [], 0.0, 0
    while len(poses) <= cycles:
        t = k * FRAME_PERIOD
        position = schedule.step(t).position
        servos.command(wiring.channels_to_angles(calibration.angles_to_channels(position)[0]), t)
        if t >= starts[len(poses)]:
            poses.append(pool.advance(t).pose.copy())
        else:
            pool.advance(t)
        k += 1
    poses = np.array(poses)
    return np.array(
        [se2.compose(se2.inverse(a), b) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    ).mean(0)


def test_calibration_recovers_the_rig_and_the_gait_swims_as_with_perfect_servos(tmp_path):
    output = tmp_path / 'servos_3link.fitted.yaml'
    old = (CONFIG / 'servos_3link.yaml').read_text()
    args = [sys.executable, '-m', 'swimmer_bringup.calibrate', str(SIM_3), '--output', str(output)]
    args += ['--hold', '0.5', '--steps', '3', '--sine-period', '3']
    done = subprocess.run(
        args + [f'--set={o}' for o in RIG_ERRORS], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert (CONFIG / 'servos_3link.yaml').read_text() == old
    print(done.stdout)
    fitted = load_calibration(output)
    truth = validate(
        RigSettings,
        {
            'servos': {
                'joint_1': {
                    'channel': 1,
                    'neutral': 1054.3,
                    'counts_per_rad': 563.5,
                    'backlash': 0.02,
                },
                'joint_2': {'channel': 0, 'neutral': 1001.6, 'counts_per_rad': 604.6, 'sign': -1},
            }
        },
        'rig',
    ).servos
    for joint in fitted.joints:
        real = truth[joint.name]
        assert joint.channel == real.channel
        assert abs(joint.neutral - real.neutral) / real.counts_per_rad < 0.005  # [rad]
        assert abs(abs(joint.counts_per_rad) / real.counts_per_rad - 1) < 0.01
        assert np.sign(joint.counts_per_rad) == real.sign
    assert fitted.joints[0].backlash == pytest.approx(0.02 + 2 * 0.005, abs=0.004)
    assert 'SIGN FLIPPED' in done.stdout and 'WIRING' in done.stdout
    # the same command again never overwrites the file it wrote
    again = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and 'never overwritten' in again.stderr
    assert load_calibration(output) == fitted

    # The gait through the fitted file on the faulty rig swims as the nominal file on a
    # perfect rig. Backlash is no calibration error (nothing in the file removes it): both
    # rigs here have none, so the comparison is of what a calibration can correct.
    correctable = [o.replace(', backlash: 0.02', '') for o in RIG_ERRORS]
    nominal = load_calibration(CONFIG / 'servos_3link.yaml')
    perfect = per_cycle_motion(SIM_3, [], nominal)
    with_fit = per_cycle_motion(SIM_3, correctable, fitted)
    uncalibrated = per_cycle_motion(SIM_3, correctable, nominal)
    scale = np.hypot(*perfect[:2])
    error_fit = np.hypot(*(with_fit - perfect)[:2]) / scale
    error_uncalibrated = np.hypot(*(uncalibrated - perfect)[:2]) / scale
    print(
        f'per-cycle (dx, dy, dbeta): perfect {perfect}, fitted {with_fit}, '
        f'uncalibrated {uncalibrated}; error fitted {error_fit:.3%}, '
        f'uncalibrated {error_uncalibrated:.3%}'
    )
    assert error_fit < 0.02
    # the turn per cycle a neutral error causes is gone: 10 times closer than uncalibrated
    assert abs(with_fit[2] - perfect[2]) < 0.1 * abs(uncalibrated[2] - perfect[2])
    assert error_uncalibrated > 0.02  # the comparison can fail
