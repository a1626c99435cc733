"""An outsider on a session's ROS graph: setpoints, arm and set_gait from another process.

    python session_intruder_peer.py NAMESPACE DURATION

In the ROS_DOMAIN_ID it is given, publishes for DURATION seconds on NAMESPACE/joint_setpoints
at 50 Hz a 3-link pose far outside the session's gait (1.1 and -1.1 rad): half the messages under a
gait id of its own, half as idle setpoints (no gait id); calls NAMESPACE/arm (false, then
true) and NAMESPACE/set_gait (stop). Prints one JSON line: the service answers and the count
of setpoints published.
"""

import json
import sys
import time

import rclpy
from rclpy.node import Node
from std_srvs.srv import SetBool
from swimmer_msgs.msg import JointSetpoints
from swimmer_msgs.srv import SetGait

POSE = 1.1  # [rad] beyond the gait's amplitude, inside the joint limits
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
    rclpy.init()
    node = Node('intruder')
    pub = node.create_publisher(JointSetpoints, f'{namespace}/joint_setpoints', 10)
    arm = node.create_client(SetBool, f'{namespace}/arm')
    set_gait = node.create_client(SetGait, f'{namespace}/set_gait')
    answers = {
        'disarm': call(node, arm, SetBool.Request(data=False)),
        'stop': call(node, set_gait, SetGait.Request(command=SetGait.Request.COMMAND_STOP)),
    }
    sent, end = 0, time.monotonic() + duration
    while time.monotonic() < end:
        msg = JointSetpoints(gait_id='' if sent % 2 else 'intruder/harmonic-1', state=2)
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.name = ['joint_1', 'joint_2']
        msg.position = [POSE, -POSE]
        pub.publish(msg)
        sent += 1
        time.sleep(0.02)
    answers['arm'] = call(node, arm, SetBool.Request(data=True))
    print(json.dumps({**answers, 'sent': sent}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
