"""A second process for the DDS test: echoes every swimmer_msgs message and serves SetGait.

Run as `python dds_echo_peer.py PREFIX`; prints READY once its endpoints exist.
"""

import sys

import rclpy
from rclpy.node import Node
from swimmer_msgs import msg
from swimmer_msgs.srv import SetGait

MESSAGE_TYPES = [
    getattr(msg, name)
    for name in (
        'Gait',
        'JointSetpoints',
        'LinkPose',
        'SwimmerState',
        'ModelPrediction',
        'CycleSummary',
        'ServoFrame',
    )
]


class EchoPeer(Node):
    """Republishes PREFIX/<Type>/ping on PREFIX/<Type>/pong; answers PREFIX/set_gait."""

    def __init__(self, prefix: str) -> None:
        super().__init__('dds_echo_peer')
        self._keep = []
        for cls in MESSAGE_TYPES:
            pub = self.create_publisher(cls, f'{prefix}/{cls.__name__}/pong', 10)
            self._keep.append(pub)
            self._keep.append(
                self.create_subscription(cls, f'{prefix}/{cls.__name__}/ping', pub.publish, 10)
            )
        self.create_service(SetGait, f'{prefix}/set_gait', self._set_gait)

    def _set_gait(self, request: SetGait.Request, response: SetGait.Response):
        gait = request.gait
        response.accepted = gait.amplitude > 0.0
        response.message = f'family {gait.family} amplitude {gait.amplitude:.3f}'
        response.gait_id = f'gait-{len(gait.amplitudes)}'
        return response


def main() -> None:
    rclpy.init()
    node = EchoPeer(sys.argv[1])
    print('READY', flush=True)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
