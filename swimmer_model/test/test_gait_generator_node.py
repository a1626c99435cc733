"""The gait_generator node over real DDS: set_gait, live parameters, refusals, setpoints."""

import math
import sys
import time
from pathlib import Path

import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from swimmer_msgs.msg import Gait, JointSetpoints
from swimmer_msgs.srv import SetGait

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
TIMEOUT = 30.0  # s, discovery on a loaded 2-core machine
RATE = 100.0  # Hz, the setpoint rate under test
SETPOINTS_QOS = QoSProfile(
    depth=5000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)


@pytest.fixture
def probe(spawn, ros_probe):
    """The gait generator as a process, and this test's probe node collecting its setpoints."""
    spawn(
        sys.executable,
        '-m',
        'swimmer_model.nodes.gait_generator',
        '--ros-args',
        '-r',
        '__ns:=/swimmer',
        '-p',
        f'robot_config:={ROBOT}',
        '-p',
        f'rate:={RATE}',
    )
    return ros_probe


def set_gait(probe, request: SetGait.Request) -> SetGait.Response:
    return probe.call(SetGait, '/swimmer/set_gait', request, TIMEOUT)


def set_frequency(probe, value: float) -> SetParameters.Response:
    parameter = Parameter(
        name='frequency',
        value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
    )
    return probe.call(
        SetParameters,
        '/swimmer/gait_generator/set_parameters',
        SetParameters.Request(parameters=[parameter]),
        TIMEOUT,
    )


def gait(**values) -> Gait:
    base = dict(
        family=Gait.FAMILY_HARMONIC_3LINK, amplitude=0.6, frequency=1.0, phase=1.0, ramp_cycles=1
    )
    base.update(values)
    return Gait(**base)


def test_set_gait_runs_refuses_changes_frequency_and_stops(probe):
    setpoints = probe.collect(JointSetpoints, '/swimmer/joint_setpoints', SETPOINTS_QOS)
    refused = set_gait(probe, SetGait.Request(gait=gait(amplitude=1.5)))
    assert not refused.accepted and 'beyond its limits' in refused.message

    accepted = set_gait(probe, SetGait.Request(gait=gait()))
    assert accepted.accepted and accepted.gait_id
    time.sleep(2.5)  # ramp in (1 s at 1 Hz), then running
    mine = [s for s in list(setpoints) if s.gait_id == accepted.gait_id]
    states = [s.state for s in mine]
    assert JointSetpoints.STATE_RAMP_IN in states and states[-1] == JointSetpoints.STATE_RUNNING
    assert max(abs(p) for s in mine for p in s.position) == pytest.approx(0.6, abs=0.01)
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in mine]
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) == pytest.approx(RATE, rel=0.05)

    # A live frequency change: accepted, and the phase advances at the new rate from then on.
    result = set_frequency(probe, 0.5)
    assert result.results[0].successful
    count = len(setpoints)
    time.sleep(1.0)
    after = setpoints[count + 5 :]
    advance = [(b.phase - a.phase) % (2 * math.pi) for a, b in zip(after, after[1:], strict=False)]
    assert sorted(advance)[len(advance) // 2] == pytest.approx(2 * math.pi * 0.5 / RATE, rel=0.1)
    too_fast = set_frequency(probe, 3.0)
    assert not too_fast.results[0].successful and 'rate limit' in too_fast.results[0].reason

    stopped = set_gait(probe, SetGait.Request(command=SetGait.Request.COMMAND_STOP))
    assert stopped.accepted
    time.sleep(6.0)  # to the cycle boundary (up to 2 s at 0.5 Hz) and the 2 s ramp out
    last = setpoints[-1]
    assert last.state == JointSetpoints.STATE_IDLE and max(map(abs, last.position)) == 0.0
    assert JointSetpoints.STATE_RAMP_OUT in {s.state for s in setpoints[count:]}
