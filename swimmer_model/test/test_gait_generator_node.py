"""The gait_generator node over real DDS: set_gait, live parameters, refusals, setpoints."""

import math
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from swimmer_msgs.msg import Gait, JointSetpoints
from swimmer_msgs.srv import SetGait

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
TIMEOUT = 30.0  # s, discovery on a loaded 2-core machine
RATE = 100.0  # Hz, the setpoint rate under test


class Client:
    """This test's node: the setpoints, the set_gait service and the parameter service."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('gait_test', context=self.context)
        self.setpoints: list[JointSetpoints] = []
        self.node.create_subscription(
            JointSetpoints,
            '/swimmer/joint_setpoints',
            self.setpoints.append,
            QoSProfile(
                depth=5000,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.VOLATILE,
            ),
        )
        self.set_gait = self.node.create_client(SetGait, '/swimmer/set_gait')
        self.params = self.node.create_client(
            SetParameters, '/swimmer/gait_generator/set_parameters'
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def call(self, client, request):
        assert client.wait_for_service(timeout_sec=TIMEOUT)
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        return future.result()

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def client(spawn):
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
    c = Client()
    yield c
    c.close()


def gait(**values) -> Gait:
    base = dict(
        family=Gait.FAMILY_HARMONIC_3LINK, amplitude=0.6, frequency=1.0, phase=1.0, ramp_cycles=1
    )
    base.update(values)
    return Gait(**base)


def test_set_gait_runs_refuses_changes_frequency_and_stops(client):
    refused = client.call(client.set_gait, SetGait.Request(gait=gait(amplitude=1.5)))
    assert not refused.accepted and 'beyond its limits' in refused.message

    accepted = client.call(client.set_gait, SetGait.Request(gait=gait()))
    assert accepted.accepted and accepted.gait_id
    client.spin(2.5)  # ramp in (1 s at 1 Hz), then running
    mine = [s for s in client.setpoints if s.gait_id == accepted.gait_id]
    states = [s.state for s in mine]
    assert JointSetpoints.STATE_RAMP_IN in states and states[-1] == JointSetpoints.STATE_RUNNING
    assert max(abs(p) for s in mine for p in s.position) == pytest.approx(0.6, abs=0.01)
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in mine]
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) == pytest.approx(RATE, rel=0.05)

    # A live frequency change: accepted, and the phase advances at the new rate from then on.
    result = client.call(
        client.params,
        SetParameters.Request(
            parameters=[
                Parameter(
                    name='frequency',
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5),
                )
            ]
        ),
    )
    assert result.results[0].successful
    count = len(client.setpoints)
    client.spin(1.0)
    after = client.setpoints[count + 5 :]
    advance = [(b.phase - a.phase) % (2 * math.pi) for a, b in zip(after, after[1:], strict=False)]
    assert sorted(advance)[len(advance) // 2] == pytest.approx(2 * math.pi * 0.5 / RATE, rel=0.1)
    too_fast = client.call(
        client.params,
        SetParameters.Request(
            parameters=[
                Parameter(
                    name='frequency',
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=3.0),
                )
            ]
        ),
    )
    assert not too_fast.results[0].successful and 'rate limit' in too_fast.results[0].reason

    stopped = client.call(client.set_gait, SetGait.Request(command=SetGait.Request.COMMAND_STOP))
    assert stopped.accepted
    client.spin(6.0)  # to the cycle boundary (up to 2 s at 0.5 Hz) and the 2 s ramp out
    last = client.setpoints[-1]
    assert last.state == JointSetpoints.STATE_IDLE and max(map(abs, last.position)) == 0.0
    assert JointSetpoints.STATE_RAMP_OUT in {s.state for s in client.setpoints[count:]}
