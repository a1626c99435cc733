"""Servo-lag compensation end to end: a simulated 3-link session whose gait generator
measures the servos' response from the mocap each cycle and leads its commands.

The simulated servos lag their commands (first order, 30 ms); the pool's truth (truth.csv)
holds the joint angles they really reached. The intended gait is the Gait message's formula
at the recorded setpoints' phase, so the figures are truth against intent, nothing the gait
generator computed: before the lead (the first running cycle) and after it.
"""

import csv
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from swimmer_bringup.session.description import load

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
CONFIG = INSTALL / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config'
SESSION = CONFIG / 'session_sim_3link.yaml'
EPS, PHI, FREQUENCY = 0.78, 0.25, 0.5
CYCLES = 8
NS = load(SESSION).namespace

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
def test_the_lead_brings_the_true_joint_angles_onto_the_intended_gait(tmp_path):
    run_dir, lag_file = tmp_path / 'run', tmp_path / 'robot' / 'servo_lag.yaml'
    exe = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'
    overrides = [
        f'gait.frequency={FREQUENCY}',
        'nodes.gait_generator.lag_compensation=true',
        f'nodes.gait_generator.servo_lag_file={lag_file}',
        f'ros.domain_id={os.environ["ROS_DOMAIN_ID"]}',
    ]
    command = [str(exe), str(SESSION), '--cycles', str(CYCLES), '--run-dir', str(run_dir)]
    command += [arg for o in overrides for arg in ('--set', o)] + ['--quiet']
    result = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stdout + result.stderr

    setpoints, exposure = [], {}
    with open(run_dir / 'session.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        topics = [f'{NS}/joint_setpoints', f'{NS}/state']
        for _, channel, _, msg in reader.iter_decoded_messages(topics=topics):
            if channel.topic.endswith('joint_setpoints'):
                if msg.state == 2:  # running
                    setpoints.append((stamp(msg), msg.phase, msg.cycle))
            else:
                exposure[msg.frame_number] = stamp(msg) - msg.latency
    t, phase, cycle = (np.array(v) for v in zip(*sorted(setpoints), strict=True))
    s = np.unwrap(phase)
    offset = np.mean(s - 2 * math.pi * FREQUENCY * t)  # the gait phase on the ROS clock
    with open(run_dir / 'truth.csv') as file:
        truth = [
            (exposure[int(row['frame'])], float(row['theta_joint_1']), float(row['theta_joint_2']))
            for row in csv.DictReader(file)
            if int(row['frame']) in exposure
        ]
    when, *angles = (np.array(v) for v in zip(*truth, strict=True))
    gait_s = 2 * math.pi * FREQUENCY * when + offset
    intended = [EPS * np.cos(gait_s - PHI / 2), EPS * np.cos(gait_s + PHI / 2)]
    error = np.stack([a - i for a, i in zip(angles, intended, strict=True)], axis=1)

    def cycle_rms(k: int) -> float:
        inside = (when >= t[cycle == k].min()) & (when < t[cycle == k].max())
        return float(np.sqrt(np.mean(error[inside] ** 2)) / EPS * 100)  # [% of eps]

    running = sorted(set(cycle.tolist()))
    before, after = cycle_rms(running[0]), [cycle_rms(k) for k in running[2:]]
    print(f'same-time rms error: {before:.2f} % of eps before the lead, after {after}')
    assert before > 3.0  # 30 ms of lag at 0.5 Hz (and the frames' 11 ms hold)
    # Under 1 % of eps for the typical cycle; a cycle of a loaded machine's late frames is
    # worse, never back where it was.
    assert np.median(after) < 1.0 and max(after) < 0.5 * before

    stored = yaml.safe_load(lag_file.read_text())['servo_lag']
    assert stored['joints'] == ['joint_1', 'joint_2']
    assert stored['windows'] >= CYCLES - 3 and stored['frequency'] == FREQUENCY
    for lag, ratio in zip(stored['lag'], stored['ratio'], strict=True):
        assert 0.015 < lag < 0.06 and 0.97 < ratio < 1.02
