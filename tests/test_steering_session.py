"""The steering node end to end: a short simulated 3-link session, real nodes over DDS.

The session runner starts the whole stack with the steering node, whose goal is a direction
of travel 20 degrees to the left of where the swimmer starts. Every cycle the node reads the
mocap pose at the boundary and sends the gait generator an offset for the cycle after next;
the simulated pool turns the swimmer. Meanwhile a console asks the node for a goal outside
the pool (refused, the goal kept). The numbers are the recorded mocap poses at the cycle
boundaries (the simulated Motive is noise-free in this session) and the recorded setpoints.
"""

import math
import os
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from swimmer_bringup.session.description import SessionError, load

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
CONFIG = INSTALL / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config'
SESSION = CONFIG / 'session_sim_3link.yaml'
GOAL = math.radians(20.0)  # [rad] direction of travel to hold; the swimmer starts at 0
DURATION = 40.0  # [s] from all nodes up: 1 ramp-in cycle and ~27 steered cycles at 0.75 Hz
GAIT = ['gait.amplitude=0.9', 'gait.phase=1.2', 'gait.frequency=0.75', 'gait.cycles=0']
NS = load(SESSION).namespace


def decoded(path: Path, topic: str) -> list:
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [
            msg for _, channel, _, msg in reader.iter_decoded_messages() if channel.topic == topic
        ]


@pytest.fixture(scope='module')
def steered_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('steering') / 'run'
    exe = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'
    overrides = [
        *GAIT,
        'steering.enabled=true',
        f'steering.goal={{mode: heading, heading: {GOAL}}}',
        'ros.allow_external_commands=true',
        f'ros.domain_id={os.environ["ROS_DOMAIN_ID"]}',  # the probe's graph
    ]
    command = [str(exe), str(SESSION), '--duration', str(DURATION), '--run-dir', str(run_dir)]
    command += [arg for o in overrides for arg in ('--set', o)] + ['--quiet']
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return run_dir, proc


def test_steering_turns_the_swimmer_to_the_goal_heading_and_keeps_it(steered_run, ros_probe):
    from swimmer_msgs.msg import SteeringStatus
    from swimmer_msgs.srv import SetSteeringGoal

    run_dir, proc = steered_run
    status = ros_probe.collect(SteeringStatus, f'{NS}/steering')
    ros_probe.wait_until(lambda: len(status) >= 3, 'three steering decisions', timeout=60.0)
    # A goal outside the pool, set while swimming: refused in one line, the goal kept.
    bad = ros_probe.call(
        SetSteeringGoal,
        f'{NS}/set_steering_goal',
        SetSteeringGoal.Request(goal='{mode: waypoints, points: [[5.0, 0.7]]}'),
    )
    assert not bad.accepted
    assert 'point 0 (5, 0.7) is outside the pool' in bad.message
    output, _ = proc.communicate(timeout=DURATION + 90)
    assert proc.returncode == 0, output

    recording = run_dir / 'session.mcap'
    decisions = decoded(recording, f'{NS}/steering')
    assert decisions, 'no steering status recorded'
    assert {d.goal for d in decisions} == {f'{{"mode": "heading", "heading": {GOAL}}}'}
    steered = [d for d in decisions if not d.held]
    assert len(steered) >= 20 and not any(d.held for d in decisions)
    # Direction of travel = body yaw (the unbent gait travels along the base link's axis).
    errors = [math.degrees(GOAL - d.pose.theta) for d in steered]
    # It starts 15-20 degrees off (the ramp in leaves the base link turned by a few degrees).
    assert errors[0] > 14.0
    late = [abs(e) for e in errors[-10:]]  # the last 10 boundaries (~13 s): turned, held
    assert sum(late) / len(late) < 3.0, [round(e, 2) for e in errors]
    assert max(late) < 5.0, [round(e, 2) for e in errors]
    # The setpoints carried the modulated gait: offsets up to the limit while it turned.
    offsets = [m.gait.offset for m in decoded(recording, f'{NS}/joint_setpoints')]
    assert max(abs(o) for o in offsets) > 0.05
    assert max(abs(o) for o in offsets) <= 0.29 + 1e-9  # within 1.2 rad - 0.9 rad - margin
    log = (run_dir / 'logs' / 'gait_generator.log').read_text()
    assert 'modulation refused' not in log
    assert (run_dir / 'logs' / 'steering.log').read_text().count('holding the gait') == 0


def test_a_session_whose_steering_would_break_the_rate_limit_is_refused_before_it_starts():
    steer = ['steering.enabled=true', 'gait.amplitude=0.9', 'gait.phase=1.2']
    load(SESSION, [*steer, 'gait.frequency=0.75'])  # the steered demo's gait: fine
    with pytest.raises(SessionError) as refused:
        load(SESSION, [*steer, 'gait.frequency=0.9'])
    # The steady gait peaks at 2 pi 0.9 Hz 0.9 rad = 5.09 rad/s (< 6), but a reversal's
    # blend adds the phase's rate: refused, naming the key to change.
    assert 'session.gait.frequency: steering (offsets to +-0.290 rad, reversals): joint_1 ' in (
        str(refused.value)
    )
    assert 'beyond its rate limit' in str(refused.value)
    with pytest.raises(SessionError, match=r'session\.steering\.goal\.points: point 0'):
        load(SESSION, [*steer, 'steering.goal={mode: waypoints, points: [[4.5, 0.7]]}'])


def test_an_approach_amplitude_not_below_the_gaits_is_refused_before_it_starts():
    steer = ['steering.enabled=true', 'gait.amplitude=0.78', 'gait.phase=1.5708']
    load(SESSION, [*steer, 'nodes.steering.approach_amplitude=0.4'])  # the lab demo's: fine
    with pytest.raises(SessionError) as refused:
        load(SESSION, [*steer, 'nodes.steering.approach_amplitude=0.78'])
    assert 'session.nodes.steering.approach_amplitude: 0.78 rad is not below the gait ' in str(
        refused.value
    )
