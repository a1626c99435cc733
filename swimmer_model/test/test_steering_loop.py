"""The steering node's core on a fake clock: which pose each cycle boundary decides on, what
a missing pose, a new gait and a goal from outside do, and what it reports. No DDS."""

import math
from dataclasses import replace
from pathlib import Path

from swimmer_pytest import LogLines as Lines

from swimmer_model.config.parameters import SteeringParams
from swimmer_model.config.robot import load_robot
from swimmer_model.control.goals import parse_goal
from swimmer_model.control.steering_controller import Pool
from swimmer_model.control.steering_loop import REFUSED, STOPPED, Level, SteeringLoop
from swimmer_model.gaits.values import GaitSpec, GaitState
from swimmer_model.supervisor_lines import GOAL_REACHED

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
S = 1_000_000_000  # [ns]
GAIT = GaitSpec('harmonic_3link', amplitude=0.78, frequency=0.5, phase=1.2, offset=0.0)
RUNNING, RAMP_IN = int(GaitState.RUNNING), int(GaitState.RAMP_IN)
POOL = Pool(4.01, 1.51, 0.10)
START = (2.0, 0.755, 0.0)


def loop(goal=None, **changes) -> tuple[SteeringLoop, Lines]:
    values = {**SteeringParams().model_dump(), **changes}
    log = Lines()
    config = parse_goal(goal, 'goal', POOL) if goal is not None else None
    return SteeringLoop(load_robot(ROBOT), POOL, config, values, log), log


def running(steering: SteeringLoop, gait_id: str = 'run/harmonic_3link-1', gait=GAIT) -> None:
    """The gait seen on the setpoints, ramping in through cycle 0 (t = 0 .. 2 s)."""
    steering.setpoints(gait_id, 0, RAMP_IN, 0, gait, 0)


def boundary(steering: SteeringLoop, cycle: int, state: int = RUNNING, gait_id=None):
    """The setpoints step to `cycle` at t = 2 cycle [s] (0.5 Hz)."""
    stamp = 2 * cycle * S
    return steering.setpoints(gait_id or steering.gait_id, cycle, state, stamp, GAIT, stamp)


def test_the_first_valid_pose_at_or_after_the_boundary_plus_the_servo_lag_decides():
    steering, log = loop()
    running(steering)
    assert log.said('steering run/harmonic_3link-1: offsets within +-0.300 rad, turns up to ')
    assert boundary(steering, 1).status is None
    assert steering.pending == (1, 2 * S + 50_000_000)  # the boundary plus servo_lag 0.05 s
    assert steering.state(True, 2 * S + 40_000_000, START).status is None  # before the lag
    assert steering.state(False, 2 * S + 60_000_000, START).status is None  # not valid
    assert steering.state(True, 2 * S + 60_000_000, (math.nan, 0.7, 0.0)).status is None
    out = steering.state(True, 2 * S + 60_000_000, START)
    assert out.modulation is not None and out.modulation.gait_id == 'run/harmonic_3link-1'
    assert out.modulation.cycle == 2 and not out.modulation.stop  # the cycle after the next
    status = out.status
    assert (status.cycle, status.stamp, status.pose, status.held) == (
        1,
        2 * S + 50_000_000,
        START,
        False,
    )
    assert status.modulation == out.modulation and status.mode == status.decision.mode
    # no goal given: the heading it travels at the first steered boundary, said once
    assert steering.goal_config.mode == 'heading' and status.goal == steering.goal_config.text()
    assert len(log.said('goal: {"mode": "heading"')) == 1
    assert steering.state(True, 2 * S + 70_000_000, START).status is None  # one per boundary
    assert steering.decisions == 1 and steering.pending is None
    assert boundary(steering, 1).status is None  # the same cycle again: nothing
    assert steering.pending is None


def test_a_boundary_with_no_pose_holds_the_gait_said_and_counted():
    steering, log = loop(goal='{mode: heading, heading: 0.3}')
    running(steering)
    boundary(steering, 1)
    late = 2 * S + 50_000_000
    assert steering.timer(late + S // 2).status is None  # exactly the timeout: not yet
    held = steering.timer(late + S // 2 + 1_000_000).status
    assert held.held and held.mode == 'held' and held.pose is None and held.decision is None
    assert held.stamp == late + S // 2 + 1_000_000 and held.cycle == 1  # stamped when held
    assert steering.pending is None and steering.held == 1
    assert log.lines[-1] == (
        'warning',
        'cycle 1: no valid pose within 0.5 s (mocap lost?): holding the gait (1 held so far)',
    )
    assert steering.health().level == Level.WARN
    assert steering.health().message == 'holding the gait: no valid pose'
    boundary(steering, 2)
    overtaken = boundary(steering, 3).status  # no pose came for 2 before 3
    assert overtaken.held and overtaken.cycle == 2 and steering.pending[0] == 3
    assert log.said('cycle 2: the next boundary came first (mocap lost?)')
    out = steering.state(True, 6 * S + 50_000_000, START)
    assert out.modulation.cycle == 4 and steering.health().level == Level.OK
    assert steering.health().values['held_cycles'] == 2


def test_only_running_cycles_of_a_steerable_gait_are_steered():
    steering, log = loop()
    running(steering)
    assert boundary(steering, 1, state=RAMP_IN).status is None and steering.pending is None
    wave = replace(GAIT, family='travelling_wave')
    steering.setpoints('run/travelling_wave-2', 0, RAMP_IN, 0, wave, 0)
    assert steering.controller is None
    assert log.lines[-1] == (
        'warning',
        'gait run/travelling_wave-2 is not a 3-link harmonic gait: not steered',
    )
    boundary(steering, 1)
    assert steering.pending is None
    steering.setpoints('run/other-3', 0, RAMP_IN, 0, None, 0)  # a family the message lacks
    assert steering.controller is None
    assert steering.gait_note == 'gait run/other-3 is not a 3-link harmonic gait: not steered'
    steering.setpoints('run/travelling_wave-2', 0, RAMP_IN, 0, wave, 0)
    health = steering.health()
    assert health.level == Level.WARN and health.message == steering.gait_note
    too_big = replace(GAIT, amplitude=1.195)
    steering.setpoints('run/harmonic_3link-3', 0, RAMP_IN, 0, too_big, 0)
    assert steering.controller is None
    assert steering.gait_note.startswith('gait run/harmonic_3link-3 not steered: amplitude: ')
    assert log.lines[-1] == ('error', steering.gait_note)
    steering.setpoints('', 0, 0, 0, GAIT, 0)
    assert steering.gait_note == 'idle' and steering.health().level == Level.OK
    assert steering.health().message == 'waiting for a gait'


def test_a_reached_goal_ramps_the_gait_out_and_refuses_new_goals():
    steering, log = loop(goal='{mode: return_to_start}', allow_external_commands=True)
    said = []
    steering.on_status = lambda event, value: said.append((event, value))
    running(steering)
    boundary(steering, 1)
    assert said == []
    out = steering.state(True, 2 * S + 50_000_000, START)  # at the start: reached
    assert said == [(GOAL_REACHED, 'return: done')]  # what the sweep's return waits for
    assert out.modulation.stop and out.modulation.cycle == 2
    assert (out.modulation.amplitude, out.modulation.phase, out.modulation.offset) == (0, 0, 0)
    assert steering.stopped and log.said('cycle 1: return: done; ramping the gait out')
    assert boundary(steering, 2).status is None and steering.pending is None
    assert steering.set_goal('{mode: heading, heading: 0}') == (False, STOPPED)
    assert steering.refused_goals == 1


def test_goals_from_outside_while_swimming():
    steering, log = loop(allow_external_commands=False)
    assert steering.set_goal('{mode: heading, heading: 0.2}') == (False, REFUSED)
    assert log.lines[-1] == ('warning', f'set_steering_goal: {REFUSED}')
    steering, log = loop(allow_external_commands=True)
    running(steering)
    accepted, message = steering.set_goal('{mode: return_to_start}')  # before the start
    assert not accepted and 'start pose is not known' in message
    accepted, message = steering.set_goal('{mode: waypoints, points: [[5.0, 0.7]]}')
    assert not accepted and 'point 0 (5, 0.7) is outside the pool' in message
    assert message.startswith('refused: set_steering_goal: points: ')
    assert steering.goal_config is None  # kept
    accepted, message = steering.set_goal('{mode: heading, heading: 0.2}')
    assert accepted and message == 'goal: {"mode": "heading", "heading": 0.2}'
    assert log.lines[-1] == ('info', f'set_steering_goal: {message}')
    boundary(steering, 1)
    steering.state(True, 2 * S + 50_000_000, START)
    assert steering.controller.goal.heading == 0.2  # the goal in force, not the start's heading
    assert steering.set_goal('{mode: return_to_start}')[0]  # the start is known now
    assert steering.refused_goals == 2
    assert steering.summary() == 'steering: 1 decisions, 0 cycles held, 2 goals refused'
    values = steering.health().values
    assert values['refused_goals'] == 2 and values['decisions'] == 1
    assert values['goal'] == '{"mode": "return_to_start"}'


def test_a_failing_controller_holds_the_gait_and_is_an_error():
    steering, log = loop()
    running(steering)
    boundary(steering, 1)

    def broken(pose):
        raise RuntimeError('no solution')

    steering.controller.decide = broken
    out = steering.state(True, 2 * S + 50_000_000, START)
    assert out.modulation is None and out.status.held and out.status.mode == 'error'
    assert log.said('cycle 1: the controller failed (RuntimeError: no solution); holding')
    health = steering.health()
    assert health.level == Level.ERROR and health.message == '1 controller failures'
    assert health.values['heading_error_deg'] == 'nan'
