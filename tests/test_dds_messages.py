"""Two processes exchange every swimmer_msgs type and call SetGait over real DDS."""

import os
import random
from pathlib import Path

ECHO_PEER = Path(__file__).with_name('dds_echo_peer.py')
TIMEOUT = 20.0  # s, discovery plus delivery on a loaded 2-core machine


def filled(cls, rng: random.Random):
    """An instance of cls with every field set to a non-default value (recursively)."""
    message = cls()
    for field, kind in message.get_fields_and_field_types().items():
        setattr(message, field, value_for(kind, rng, cls, field))
    return message


def value_for(kind: str, rng: random.Random, cls, field: str):
    if kind.startswith('sequence<'):
        inner = kind[len('sequence<') : -1].split(',')[0]
        return [value_for(inner, rng, cls, field) for _ in range(rng.randint(1, 4))]
    if kind in ('double', 'float'):
        return rng.uniform(-10, 10)
    if kind == 'boolean':
        return True
    if kind in ('uint8', 'uint16', 'uint32', 'uint64', 'int32', 'int64'):
        return rng.randint(1, 200)
    if kind == 'string':
        return f'{field}-{rng.randint(0, 999)}'
    package, name = kind.split('/')
    module = __import__(f'{package}.msg', fromlist=[name])
    return filled(getattr(module, name), rng)


def test_every_message_type_and_set_gait_cross_process(ros_probe, spawn, python):
    from swimmer_msgs import msg
    from swimmer_msgs.srv import SetGait

    prefix = f'/dds_test_{os.getpid()}'
    peer = spawn(python, str(ECHO_PEER), prefix)
    assert peer.stdout.readline().strip() == 'READY'

    rng = random.Random(7)
    types = [
        msg.Gait,
        msg.JointSetpoints,
        msg.LinkPose,
        msg.SwimmerState,
        msg.ModelPrediction,
        msg.CycleSummary,
        msg.ServoFrame,
    ]
    for cls in types:
        sent = filled(cls, rng)
        pub = ros_probe.node.create_publisher(cls, f'{prefix}/{cls.__name__}/ping', 10)
        received = ros_probe.collect(cls, f'{prefix}/{cls.__name__}/pong', 10)

        def echoed(pub=pub, sent=sent, received=received) -> bool:
            pub.publish(sent)
            return bool(received)

        ros_probe.wait_until(echoed, f'{cls.__name__} to come back', TIMEOUT, poll=0.1)
        assert received[0] == sent, cls.__name__

    request = SetGait.Request(
        command=SetGait.Request.COMMAND_SET,
        gait=msg.Gait(amplitude=0.78, phase=0.25, amplitudes=[1.0, 2.0]),
    )
    response = ros_probe.call(SetGait, f'{prefix}/set_gait', request, TIMEOUT)
    assert response.accepted
    assert response.message == 'family 0 amplitude 0.780'
    assert response.gait_id == 'gait-2'

    refused = SetGait.Request(gait=msg.Gait(amplitude=0.0))
    assert not ros_probe.call(SetGait, f'{prefix}/set_gait', refused, TIMEOUT).accepted
