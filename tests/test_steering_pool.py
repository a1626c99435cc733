"""The steering controller against the simulated pool, faster than real time (no ROS).

The pool integrates the true joint angles (commanded gait plus a servo calibration offset
the controller is not told of); the controller sees only the pool's base-link poses at cycle
boundaries, as it would see the mocap. Numbers are the pool's truth, not the controller's.
"""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swimmer_driver.sim.pool import PoolSettings
from swimmer_driver.sim.schema import SimConfig
from swimmer_driver.sim.settings import pool_settings
from swimmer_driver.sim.steering_run import run_steering
from swimmer_model.config.pool_geometry import LAB_POOL
from swimmer_model.config.robot import load_robot
from swimmer_model.control.cycle_map import CycleMap, SteeringCommand
from swimmer_model.control.steering_controller import (
    Decision,
    FollowWaypoints,
    HoldHeading,
    Pool,
    ReturnTo,
    StayInPool,
    SteeringController,
)
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.gaits.modulated import HarmonicCoefficients, ModulatedHarmonic
from swimmer_model.physics import se2
from swimmer_model.physics.simulate import net_motion

CONFIG = Path(__file__).resolve().parents[1] / 'swimmer_bringup' / 'config'
FREQUENCY = 0.5  # [Hz]
SERVO_OFFSET = (0.22, 0.0)  # [rad] joint_1's servo holds 0.22 rad when told 0
SETTINGS = PoolSettings(step=1e-2)  # 200 samples per cycle: enough for these smooth gaits
COARSE = PoolSettings(step=2e-2)  # for the long runs: poses within 1e-6 m of the fine step
POOL = Pool(4.01, 1.51, 0.10)
START = (2.0, 0.755, 0.0)


@pytest.fixture(scope='module')
def cycle_map():
    robot = load_robot(CONFIG / 'robot_3link.yaml')
    return CycleMap(robot.swimmer, SteeringCommand('harmonic_3link', 2, 0.78, math.pi / 2), 0.4)


class OpenLoop:
    """The same gait every cycle, whatever the pose: today's open-loop swimmer."""

    def __init__(self, cycle_map):
        self.cycle_map = cycle_map

    def decide(self, pose):
        return Decision(self.cycle_map.gait, 'open loop', (), 0.0, 0.0, 1.0, math.inf)


def test_cycle_map_matches_the_model_and_reverses_with_the_phase(cycle_map):
    swimmer = cycle_map.swimmer
    for offset in (0.0, 0.13, -0.3):
        direct = net_motion(swimmer, ThreeLinkHarmonic(0.78, math.pi / 2, offset))
        expected = np.array([direct.X * direct.length, direct.Y * direct.length, direct.dbeta])
        # table interpolation over 41 offsets: the turn is close to linear in the offset
        assert cycle_map.motion(offset) == pytest.approx(expected, abs=2e-5)
    # The phase reversed runs the mirrored gait backwards in time: the same turn, travelling
    # the other way (the stride seen from the cycle's start differs: another start shape).
    forward, backward = cycle_map.motion(0.2, 1), cycle_map.motion(-0.2, -1)
    assert backward[2] == pytest.approx(forward[2], rel=0.02)
    assert forward[0] > 0 > backward[0]
    turn = cycle_map.motion(0.2)[2]
    assert cycle_map.offset_for_turn(turn) == pytest.approx(0.2, abs=1e-3)


def test_modulated_gait_is_continuous_and_ends_each_blend_on_the_new_gait():
    start = HarmonicCoefficients((0.78, 0.78), (-0.4, 0.4), (0.0, 0.0))
    new = HarmonicCoefficients((0.78, 0.78), (0.4, -0.4), (0.3, 0.3))
    gait = ModulatedHarmonic(start, 2 * math.pi)
    gait.set_cycle(1, new)
    t = np.linspace(0.0, 3.0, 30001)
    theta, rate = gait.theta(t), gait.theta_dot(t)
    assert np.max(np.abs(np.diff(theta, axis=0))) < 0.001  # no step anywhere
    numeric = np.gradient(theta, t, axis=0)
    assert np.max(np.abs(numeric[1:-1] - rate[1:-1])) < 1e-3  # theta_dot is theta's rate
    later = t >= 2.0
    expected = 0.3 + 0.78 * np.cos(2 * math.pi * t[later, None] + np.array([0.4, -0.4]))
    assert theta[later] == pytest.approx(expected, abs=1e-12)


def test_heading_held_within_3_degrees_where_the_open_loop_swimmer_turns(cycle_map):
    open_loop = run_steering(OpenLoop(cycle_map), FREQUENCY, 50, START, SERVO_OFFSET, SETTINGS)
    drift = math.degrees(open_loop[-1].pose[2] - open_loop[0].pose[2])
    assert abs(drift) >= 20.0  # the calibration offset turns the open-loop swimmer

    controller = SteeringController(cycle_map, HoldHeading(0.0), POOL)
    records = run_steering(controller, FREQUENCY, 50, START, SERVO_OFFSET, SETTINGS)
    travel = cycle_map.travel_angle()
    errors = [abs(math.degrees(se2.wrap(r.pose[2] + travel))) for r in records]
    assert np.mean(errors) < 3.0
    assert records[-1].pose[0] - records[0].pose[0] > 0.1  # and it still swims forward
    assert controller.bias == pytest.approx(open_loop[-1].pose[2] / 50, rel=0.3)  # learned


def test_patrol_never_comes_within_10_cm_of_a_wall_in_500_cycles(cycle_map):
    controller = SteeringController(cycle_map, StayInPool(), POOL)
    records = run_steering(controller, FREQUENCY, 500, (2.0, 0.755, 0.3), SERVO_OFFSET, SETTINGS)
    assert len(records) == 501
    assert min(r.clearance for r in records) > 0.10  # the pool's truth, sampled in each cycle
    xs = [r.pose[0] for r in records]
    assert max(xs) - min(xs) > 1.0  # it swims, reversing before the walls
    assert any('wall' in r.decision.mode for r in records)


def test_rectangle_of_waypoints_then_back_to_the_start(cycle_map):
    # The corners of a 1.0 x 0.5 m rectangle at the pool's centre, with the servo offset
    # that turns the open-loop swimmer; then the return to the start pose.
    corners = ((1.505, 0.505), (2.505, 0.505), (2.505, 1.005), (1.505, 1.005))
    controller = SteeringController(cycle_map, FollowWaypoints(corners, 0.05), POOL)
    records = run_steering(controller, FREQUENCY, 4000, START, SERVO_OFFSET, COARSE)
    assert records[-1].decision.mode == 'waypoints: done'
    for k, corner in enumerate(corners):
        closest = min(math.dist(r.pose[:2], corner) for r in records)
        assert closest < 0.05, f'corner {k} missed by {closest:.3f} m'
    assert min(r.clearance for r in records) > 0.10

    controller.set_goal(ReturnTo(START))
    back = run_steering(controller, FREQUENCY, 2000, records[-1].pose, SERVO_OFFSET, COARSE)
    assert back[-1].decision.mode == 'return: done'
    assert math.dist(back[-1].pose[:2], START[:2]) < 0.05
    assert abs(math.degrees(se2.wrap(back[-1].pose[2] - START[2]))) < 5.0
    assert min(r.clearance for r in back) > 0.10


def lab_pool(swimmer) -> PoolSettings:
    """The lab preset's water for this robot (drag from the literature, floating links,
    walls), its servos exact but for SERVO_OFFSET: the pool disagrees with the model the
    controller predicts with (its drag propels: 1.6 m in 50 cycles, open loop)."""
    config = SimConfig.model_validate({'preset': 'lab', 'servos': {'enabled': False}})
    return replace(pool_settings(config, swimmer, LAB_POOL), step=2e-2)


def test_in_the_lab_pool_the_heading_holds_and_the_rectangle_and_return_are_reached(cycle_map):
    settings = lab_pool(cycle_map.swimmer)
    start = (0.8, 0.755, 0.0)  # 50 lab cycles are 1.6 m of pool
    open_loop = run_steering(OpenLoop(cycle_map), FREQUENCY, 50, start, SERVO_OFFSET, settings)
    assert abs(math.degrees(open_loop[-1].pose[2] - open_loop[0].pose[2])) >= 20.0
    controller = SteeringController(cycle_map, HoldHeading(0.0), POOL)
    records = run_steering(controller, FREQUENCY, 50, start, SERVO_OFFSET, settings)
    travel = cycle_map.travel_angle()
    assert np.mean([abs(math.degrees(se2.wrap(r.pose[2] + travel))) for r in records]) < 3.0

    corners = ((1.505, 0.505), (2.505, 0.505), (2.505, 1.005), (1.505, 1.005))
    controller = SteeringController(cycle_map, FollowWaypoints(corners, 0.05), POOL)
    records = run_steering(controller, FREQUENCY, 2000, START, SERVO_OFFSET, settings)
    assert records[-1].decision.mode == 'waypoints: done'
    for k, corner in enumerate(corners):
        closest = min(math.dist(r.pose[:2], corner) for r in records)
        assert closest < 0.05, f'corner {k} missed by {closest:.3f} m'
    controller.set_goal(ReturnTo(START))
    back = run_steering(controller, FREQUENCY, 1500, records[-1].pose, SERVO_OFFSET, settings)
    assert back[-1].decision.mode == 'return: done'
    assert math.dist(back[-1].pose[:2], START[:2]) < 0.05
    assert abs(math.degrees(se2.wrap(back[-1].pose[2] - START[2]))) < 5.0
    assert min(r.clearance for r in records + back) > 0.10


def test_in_the_lab_pool_the_approach_amplitude_lands_what_the_full_stride_steps_over():
    # The lab demo's course: two waypoints 0.2 m apart, then back to the start within 5 cm
    # and 5 deg, in 10 minutes (300 cycles at 0.5 Hz). The lab water carries the full gait
    # 6 cm per cycle, twice the 3 cm arrival circle of a 5 cm tolerance: without the
    # approach amplitude the swimmer shuttles past the start for the whole 10 minutes.
    robot = load_robot(CONFIG / 'robot_3link.yaml')
    settings = lab_pool(robot.swimmer)
    full = SteeringCommand('harmonic_3link', 2, 0.78, math.pi / 2)
    cycle_map, approach = (
        CycleMap(robot.swimmer, g, 0.4) for g in (full, replace(full, amplitude=0.4))
    )
    start, points = (2.0, 0.68, 0.0), ((2.2, 0.72), (2.0, 0.70))
    runs = {}
    for name, slow in (('full', None), ('approach', approach)):
        controller = SteeringController(cycle_map, FollowWaypoints(points, 0.05, start), POOL, slow)
        runs[name] = run_steering(controller, FREQUENCY, 300, start, SERVO_OFFSET, settings)
    assert runs['full'][-1].decision.mode == 'return'  # still on its way after 300 cycles
    records = runs['approach']
    assert records[-1].decision.mode == 'return: done' and len(records) < 300
    for point in points:
        assert min(math.dist(r.pose[:2], point) for r in records) < 0.05
    assert math.dist(records[-1].pose[:2], start[:2]) < 0.05
    assert abs(math.degrees(se2.wrap(records[-1].pose[2] - start[2]))) < 5.0
    assert min(r.clearance for r in records) > 0.10
    # Slowed only within three strides of a target (113 of 146 cycles on this short course).
    amplitudes = [r.decision.gait.amplitude for r in records[:-1]]
    assert 0 < amplitudes.count(0.4) < len(amplitudes)
