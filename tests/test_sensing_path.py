"""The sensing path over real UDP: simulated pool (sim_hardware, gait standalone, 1 mm marker
noise, occlusions, dropped frames) -> NatNet -> mocap_bridge -> SwimmerState, against the
pool's ground truth CSV."""

import csv
import math
import signal
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_probe import ros_args, wait_until
from swimmer_msgs.msg import SwimmerState

from swimmer_bringup.session.sim_hardware import resolve_sim_config
from swimmer_model.physics.se2 import wrap
from swimmer_model.ros.qos import DATA_QOS

CONFIG = Path(__file__).resolve().parents[1] / 'swimmer_bringup' / 'config'
SESSION = CONFIG / 'session_sim_3link.yaml'
WINDOW = 25  # [frames], the session's smoothing
STATES = 500  # 5 s of mocap at 100 Hz
TIMEOUT = 30.0  # [s] start-up and streaming on a loaded 2-core machine
SIM = (
    'hardware.sim.marker_noise=0.001',
    'hardware.sim.occlusion_rate=0.05',
    'hardware.sim.drop_rate=0.02',
    'hardware.sim.seed=4',
    'gait.frequency=0.5',
    'gait.ramp_cycles=1',  # a 0-cycle ramp is refused: it steps the joints
)

pytestmark = pytest.mark.ros


def rms(errors) -> float:
    return float(np.sqrt(np.mean(np.square(errors))))


def test_pool_to_swimmer_state_matches_the_truth(ros_probe, spawn, python, tmp_path):
    states = ros_probe.collect(SwimmerState, '/swimmer/state', DATA_QOS)
    diagnostics = ros_probe.collect(DiagnosticArray, '/diagnostics', 10)
    truth_csv = tmp_path / 'truth.csv'
    config = resolve_sim_config(SESSION, list(SIM), tmp_path / 'sim.yaml', serial_tcp_port=0)
    sim = spawn(
        python,
        '-m',
        'swimmer_driver.sim.hardware_main',
        '--config',
        str(config),
        '--truth',
        str(truth_csv),
        '--gait-standalone',
        stderr=None,
    )
    announced = {}
    for line in sim.stdout:
        if line.strip() == 'READY':
            break
        key, _, value = line.partition(' ')
        announced[key] = value.split()
    host, port = announced['NATNET']
    bridge = spawn(
        python,
        '-m',
        'swimmer_driver.nodes.mocap_bridge',
        *ros_args(
            f'robot_config:={CONFIG / "robot_3link.yaml"}',
            f'mocap_config:={CONFIG / "mocap_3link.yaml"}',
            f'server_address:={host}',
            f'command_port:={port}',
            f'smoothing_window:={WINDOW}',
            'diagnostics_period:=0.5',
        ),
    )
    wait_until(lambda: len(states) >= STATES, f'{STATES} states', TIMEOUT)
    sim.send_signal(signal.SIGINT)
    assert sim.wait(timeout=10) == 0
    count = len(diagnostics)
    wait_until(lambda: len(diagnostics) >= count + 2, 'two more diagnostics', TIMEOUT)
    bridge.send_signal(signal.SIGINT)
    out, _ = bridge.communicate(timeout=10)
    assert bridge.returncode == 0 and 'Traceback' not in out, out

    with truth_csv.open() as file:
        truth = {int(row['frame']): row for row in csv.DictReader(file)}
    by_frame = {msg.frame_number: msg for msg in states}
    frames = sorted(by_frame)
    # Nothing lost on the way; what the pool dropped is missing and counted.
    assert frames == [f for f in sorted(truth) if frames[0] <= f <= frames[-1]]
    assert frames[-1] - frames[0] + 1 - len(frames) > 0
    # The bridge counts the drops since its own first frame: it joined the stream after the
    # pool started and before this subscriber matched its publisher, and it got the tail of
    # what the pool sent, one state per frame.
    published = int(out.split('mocap_bridge: published ')[1].split()[0])
    assert published >= len(states)
    received = sorted(truth)[-published:]
    values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert int(values['dropped frames total']) == received[-1] - received[0] + 1 - published

    def column(frame: int, *names: str) -> np.ndarray:
        return np.array([float(truth[frame][name]) for name in names])

    # Occlusions: flagged per link, NaN, and the state invalid.
    tracked = {f: [link.valid for link in by_frame[f].links_raw] for f in frames}
    lost = sum(not ok for f in frames for ok in tracked[f])
    assert 0 < lost < 0.15 * 3 * len(frames)
    for f in frames:
        msg = by_frame[f]
        assert [link.valid for link in msg.links] == tracked[f]
        assert all(
            math.isnan(link.x) != ok for link, ok in zip(msg.links_raw, tracked[f], strict=True)
        )
        assert not msg.valid or all(tracked[f])

    good = [f for f in frames if by_frame[f].valid]
    assert len(good) > 0.7 * len(frames)
    # Raw (low latency) values against the truth of the same frame.
    raw = np.array([[(p.x, p.y, p.yaw) for p in by_frame[f].links_raw] for f in good])
    body = np.array([column(f, 'x', 'y', 'beta') for f in good])
    theta = np.array([column(f, 'theta_joint_1', 'theta_joint_2') for f in good])
    assert rms(raw[:, 1, :2] - body[:, :2]) < 0.002  # [m]
    assert rms(wrap(raw[:, 1, 2] - body[:, 2])) < 0.01  # [rad]
    assert rms(wrap(np.diff(raw[:, :, 2], axis=1) - theta)) < 0.015  # [rad], 2 links' noise

    # Smoothed values against the truth smoothed the same way (the frames the bridge got).
    def smoothed_truth(frame: int, links: tuple[int, ...], *names: str) -> np.ndarray:
        window = [
            g
            for g in range(frame - WINDOW + 1, frame + 1)
            if g in by_frame and all(tracked[g][k] for k in links)
        ]
        return np.mean([column(g, *names) for g in window], axis=0)

    # The frames whose whole window this subscriber saw: the bridge's window also holds the
    # frames before this subscriber matched, whose tracking it did not see.
    whole = [f for f in good if f - WINDOW + 1 >= frames[0]]
    joints = np.array([by_frame[f].joint_angles for f in whole])
    expected = np.array(
        [
            [
                smoothed_truth(f, (0, 1), 'theta_joint_1')[0],
                smoothed_truth(f, (1, 2), 'theta_joint_2')[0],
            ]
            for f in whole
        ]
    )
    assert rms(joints - expected) < 0.01  # [rad]
    assert np.ptp(expected) > 1.0  # the gait was running
    pose = np.array([(by_frame[f].body_pose.x, by_frame[f].body_pose.y) for f in whole])
    assert rms(pose - [smoothed_truth(f, (1,), 'x', 'y') for f in whole]) < 0.002  # [m]
