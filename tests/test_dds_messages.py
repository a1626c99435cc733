"""Two processes exchange every swimmer_msgs type and call SetGait over real DDS."""

import os
import random
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.node import Node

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


@pytest.fixture
def node():
    context = rclpy.Context()
    rclpy.init(context=context)
    test_node = Node('dds_test', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(test_node)
    yield test_node, executor
    executor.shutdown()
    test_node.destroy_node()
    rclpy.shutdown(context=context)


def test_every_message_type_and_set_gait_cross_process(node, spawn, python):
    from swimmer_msgs import msg
    from swimmer_msgs.srv import SetGait

    test_node, executor = node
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
        received = []
        pub = test_node.create_publisher(cls, f'{prefix}/{cls.__name__}/ping', 10)
        test_node.create_subscription(cls, f'{prefix}/{cls.__name__}/pong', received.append, 10)
        deadline = time.monotonic() + TIMEOUT
        while not received and time.monotonic() < deadline:
            pub.publish(sent)
            executor.spin_once(timeout_sec=0.1)
        assert received, f'{cls.__name__} did not come back within {TIMEOUT} s'
        assert received[0] == sent, cls.__name__

    client = test_node.create_client(SetGait, f'{prefix}/set_gait')
    assert client.wait_for_service(timeout_sec=TIMEOUT)
    request = SetGait.Request(
        command=SetGait.Request.COMMAND_SET,
        gait=msg.Gait(amplitude=0.78, phase=0.25, amplitudes=[1.0, 2.0]),
    )
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    response = future.result()
    assert response.accepted
    assert response.message == 'family 0 amplitude 0.780'
    assert response.gait_id == 'gait-2'

    future = client.call_async(SetGait.Request(gait=msg.Gait(amplitude=0.0)))
    executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    assert not future.result().accepted
