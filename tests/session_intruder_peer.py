"""An outsider on a session's ROS graph: setpoints, modulations, arm and set_gait from another
process.

    python session_intruder_peer.py NAMESPACE DURATION [GAIT_ID]

In the ROS_DOMAIN_ID it is given, publishes for DURATION seconds on NAMESPACE/joint_setpoints
at 50 Hz a 3-link pose far outside the session's gait (1.1 and -1.1 rad), in turn under a gait
id of its own and as idle setpoints (no gait id). Given the session's GAIT_ID (as its
setpoints carry it), every third message is under that id instead, stamped AHEAD s in the
future so that the session's own setpoints would look out of order, and every
MODULATION_EVERY messages it sends a GaitModulation for the session's next cycle (seen on
its setpoints), in turn an offset of OFFSET rad and a stop. Calls NAMESPACE/arm (false, then
true) and NAMESPACE/set_gait (stop). Prints one JSON line: the service answers and the counts
of setpoints and modulations sent.
"""

import json
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from std_srvs.srv import SetBool
from swimmer_msgs.msg import GaitModulation, JointSetpoints
from swimmer_msgs.srv import SetGait

POSE = 1.1  # [rad] beyond the gait's amplitude, inside the joint limits
AHEAD = 0.4  # [s] its copies of the session's gait are stamped this far ahead
OFFSET = 0.3  # [rad] the offset it asks the gait generator for
MODULATION_EVERY = 5  # setpoints between its modulations
SERVICE_TIMEOUT = 20.0  # s


def call(node: Node, client, request) -> dict:
    if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT):
        return {'error': f'no service {client.srv_name}'}
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=SERVICE_TIMEOUT)
    result = future.result()
    if result is None:
        return {'error': 'no answer'}
    ok = getattr(result, 'success', getattr(result, 'accepted', None))
    return {'ok': bool(ok), 'message': result.message}


def main() -> int:
    namespace, duration = sys.argv[1].rstrip('/'), float(sys.argv[2])
    gait_id = sys.argv[3] if len(sys.argv) > 3 else ''
    kinds = ['intruder/harmonic-1', ''] + ([gait_id] if gait_id else [])
    rclpy.init()
    node = Node('intruder')
    pub = node.create_publisher(JointSetpoints, f'{namespace}/joint_setpoints', 10)
    modulations = node.create_publisher(GaitModulation, f'{namespace}/gait_modulation', 10)
    seen: list[JointSetpoints] = []  # the session's latest setpoint

    def session_setpoint(msg: JointSetpoints) -> None:
        if msg.gait_id == gait_id and list(msg.position) != [POSE, -POSE]:  # not its own
            seen[:] = [msg]

    node.create_subscription(JointSetpoints, f'{namespace}/joint_setpoints', session_setpoint, 10)
    arm = node.create_client(SetBool, f'{namespace}/arm')
    set_gait = node.create_client(SetGait, f'{namespace}/set_gait')
    answers = {
        'disarm': call(node, arm, SetBool.Request(data=False)),
        'stop': call(node, set_gait, SetGait.Request(command=SetGait.Request.COMMAND_STOP)),
    }
    sent = modulated = 0
    end = time.monotonic() + duration
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.0)
        now = node.get_clock().now()
        copied = gait_id and kinds[sent % len(kinds)] == gait_id
        msg = JointSetpoints(gait_id=kinds[sent % len(kinds)], state=2)
        msg.header.stamp = (now + Duration(seconds=AHEAD if copied else 0.0)).to_msg()
        msg.name = ['joint_1', 'joint_2']
        msg.position = [POSE, -POSE]
        if copied and seen:
            msg.cycle = seen[0].cycle
        pub.publish(msg)
        sent += 1
        if sent % MODULATION_EVERY == 0 and seen:
            gait = seen[0].gait
            stop = modulated % 2 == 1
            modulation = GaitModulation(
                gait_id=gait_id,
                cycle=seen[0].cycle + 1,
                amplitude=gait.amplitude,
                phase=gait.phase,
                offset=0.0 if stop else OFFSET,
                stop=stop,
            )
            modulation.header.stamp = now.to_msg()
            modulations.publish(modulation)
            modulated += 1
        time.sleep(0.02)
    answers['arm'] = call(node, arm, SetBool.Request(data=True))
    print(json.dumps({**answers, 'sent': sent, 'modulations': modulated}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
