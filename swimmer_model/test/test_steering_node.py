"""The steering node over real DDS: setpoints and states in, its modulation, status and
/diagnostics out, its goal service (the behaviour behind them: test_steering_loop)."""

import sys
from pathlib import Path

from ros_probe import ros_args
from swimmer_msgs.msg import Gait, GaitModulation, JointSetpoints, SteeringStatus, SwimmerState
from swimmer_msgs.srv import SetSteeringGoal

from swimmer_model.gait_generator.command import modulation_tag
from swimmer_model.ros.gait_messages import modulation_from_msg
from swimmer_model.ros.stamps import stamp_ns
from swimmer_model.trust.command_key import CommandSigner, create_key, load_key

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
TIMEOUT = 30.0  # s, discovery on a loaded 2-core machine
GAIT_ID = 'test/harmonic_3link-1'
BOUNDARY = 100  # [s] the stamp of cycle 1's first setpoint


def setpoints(cycle: int, state: int, sec: int) -> JointSetpoints:
    msg = JointSetpoints(name=['joint_1', 'joint_2'], position=[0.0, 0.0], velocity=[0.0, 0.0])
    msg.gait_id, msg.cycle, msg.state = GAIT_ID, cycle, state
    msg.gait = Gait(family=Gait.FAMILY_HARMONIC_3LINK, amplitude=0.78, frequency=0.5, phase=1.2)
    msg.header.stamp.sec = sec
    return msg


def state(sec: int, nanosec: int) -> SwimmerState:
    msg = SwimmerState(valid=True)
    msg.body_pose.x, msg.body_pose.y = 2.0, 0.755
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


def test_a_boundary_and_a_pose_give_a_modulation_and_a_status(spawn, ros_probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    key = create_key(tmp_path / 'command.key')
    spawn(
        sys.executable,
        '-m',
        'swimmer_model.nodes.steering',
        *ros_args(f'robot_config:={ROBOT}', 'diagnostics_period:=0.2', f'command_key_file:={key}'),
    )
    modulations = ros_probe.collect(GaitModulation, '/swimmer/gait_modulation')
    status = ros_probe.collect(SteeringStatus, '/swimmer/steering')
    diagnostics = ros_probe.collect(DiagnosticArray, '/diagnostics')
    node = ros_probe.node
    setpoint_pub = node.create_publisher(JointSetpoints, '/swimmer/joint_setpoints', 10)
    state_pub = node.create_publisher(SwimmerState, '/swimmer/state', 10)
    ros_probe.wait_until(
        lambda: setpoint_pub.get_subscription_count() and state_pub.get_subscription_count(),
        'the steering node subscribed',
        TIMEOUT,
    )
    setpoint_pub.publish(setpoints(0, JointSetpoints.STATE_RAMP_IN, BOUNDARY - 2))
    ros_probe.wait_until(
        lambda: any(GAIT_ID in s.values[0].value for d in diagnostics for s in d.status),
        'the gait on /diagnostics',
        TIMEOUT,
    )
    setpoint_pub.publish(setpoints(1, JointSetpoints.STATE_RUNNING, BOUNDARY))
    state_pub.publish(state(BOUNDARY, 60_000_000))  # after the servo lag of 0.05 s
    ros_probe.wait_until(lambda: modulations and status, 'the modulation and status', TIMEOUT)
    assert modulations[0].gait_id == GAIT_ID and modulations[0].cycle == 2
    assert modulations[0].header.stamp.sec > 0  # stamped as it was sent
    signed = modulations[0]  # with the session's key
    expected = modulation_tag(
        CommandSigner(load_key(key)), modulation_from_msg(signed), stamp_ns(signed.header.stamp)
    )
    assert bytes(signed.tag) == expected
    decision = status[0]
    assert (decision.gait_id, decision.cycle, decision.target_cycle) == (GAIT_ID, 1, 2)
    assert (decision.header.stamp.sec, decision.header.stamp.nanosec) == (BOUNDARY, 50_000_000)
    assert (decision.pose.x, decision.pose.y) == (2.0, 0.755) and not decision.held
    assert decision.offset == modulations[0].offset and decision.mode
    assert decision.goal.startswith('{"mode": "heading"')
    names = {s.name for d in diagnostics for s in d.status}
    assert names == {'/swimmer/steering'}

    refused = ros_probe.call(
        SetSteeringGoal,
        '/swimmer/set_steering_goal',
        SetSteeringGoal.Request(goal='{mode: waypoints, points: [[5.0, 0.7]]}'),
        TIMEOUT,
    )
    assert not refused.accepted and 'point 0 (5, 0.7) is outside the pool' in refused.message
