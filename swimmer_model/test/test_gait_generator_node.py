"""The gait_generator node over real DDS: its service, parameters and topic answer."""

import sys
import time
from pathlib import Path

import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import ros_args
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
        *ros_args(f'robot_config:={ROBOT}', f'rate:={RATE}'),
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


def test_set_gait_and_the_parameters_answer_over_dds_and_the_setpoints_flow_at_the_rate(probe):
    """What only DDS answers: the service and parameter replies, the topic and its rate (the
    behaviour behind them: test_gait_command)."""
    setpoints = probe.collect(JointSetpoints, '/swimmer/joint_setpoints', SETPOINTS_QOS)
    refused = set_gait(probe, SetGait.Request(gait=gait(amplitude=1.5)))
    assert not refused.accepted and 'beyond its limits' in refused.message

    accepted = set_gait(probe, SetGait.Request(gait=gait()))
    assert accepted.accepted and accepted.gait_id
    time.sleep(2.5)  # ramp in (1 s at 1 Hz), then running
    mine = [s for s in list(setpoints) if s.gait_id == accepted.gait_id]
    assert mine[-1].state == JointSetpoints.STATE_RUNNING
    assert list(mine[-1].name) == ['joint_1', 'joint_2'] and mine[-1].gait.amplitude == 0.6
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in mine]
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) == pytest.approx(RATE, rel=0.05)

    result = set_frequency(probe, 0.5)
    assert result.results[0].successful
    probe.wait_until(lambda: setpoints[-1].gait.frequency == 0.5, 'the new frequency')
    too_fast = set_frequency(probe, 3.0)
    assert not too_fast.results[0].successful and 'rate limit' in too_fast.results[0].reason

    stopped = set_gait(probe, SetGait.Request(command=SetGait.Request.COMMAND_STOP))
    assert stopped.accepted and stopped.message == 'ramping out to the neutral shape'
