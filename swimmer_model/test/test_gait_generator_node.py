"""The gait_generator node over real DDS: its service, parameters and topic answer."""

import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import ros_args
from swimmer_msgs.msg import Gait, JointSetpoints
from swimmer_msgs.srv import SetGait

from swimmer_model.ros.stamps import stamp_ns
from swimmer_model.trust.command_key import CommandSigner, create_key, load_key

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


def test_with_a_key_it_signs_its_setpoints_and_says_its_health_on_diagnostics(
    spawn, ros_probe, tmp_path
):
    """With command_key_file: each JointSetpoints' tag verifies under the key, and the
    gait generator's status is on /diagnostics (test_gait_command: what it refuses)."""
    key = create_key(tmp_path / 'command.key')
    params = (f'robot_config:={ROBOT}', f'rate:={RATE}', f'command_key_file:={key}')
    spawn(sys.executable, '-m', 'swimmer_model.nodes.gait_generator', *ros_args(*params))
    setpoints = ros_probe.collect(JointSetpoints, '/swimmer/joint_setpoints', SETPOINTS_QOS)
    diagnostics = ros_probe.collect(DiagnosticArray, '/diagnostics')
    ros_probe.wait_until(lambda: len(setpoints) > 5 and diagnostics, 'setpoints and health')
    signer = CommandSigner(load_key(key))
    for s in setpoints[:5]:
        fields = (s.name, s.position, s.velocity, s.gait_id, s.cycle, s.state)
        assert bytes(s.tag) == signer.setpoint_tag(stamp_ns(s.header.stamp), *fields)
    status = diagnostics[-1].status[0]
    assert status.name == '/swimmer/gait_generator' and status.level == DiagnosticStatus.OK
    assert {v.key: v.value for v in status.values}['unsigned_modulations'] == '0'


def test_a_key_file_it_cannot_use_stops_its_start_in_one_line(spawn, tmp_path):
    shared = tmp_path / 'command.key'
    shared.write_text('00' * 32)
    shared.chmod(0o644)
    params = (f'robot_config:={ROBOT}', f'command_key_file:={shared}')
    proc = spawn(sys.executable, '-m', 'swimmer_model.nodes.gait_generator', *ros_args(*params))
    out, _ = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 1 and 'Traceback' not in out
    assert out.strip().splitlines()[-1] == (
        f'gait_generator: error: {shared}: the command key is readable by others (chmod 600 it)'
    )
