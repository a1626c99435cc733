"""The shared probe (ros_ws/tools/ros_probe.py) against a second node in its own context:
collecting, stamped receipts, QoS, service calls, waits and their timeouts, teardown."""

import time

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import RosProbe, wait_until
from std_msgs.msg import String
from std_srvs.srv import SetBool

pytestmark = pytest.mark.ros

TIMEOUT = 20.0  # [s] discovery on a loaded 2-core machine
LATCHED = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


@pytest.fixture
def peer():
    other = RosProbe('ros_probe_peer')
    yield other
    other.close()


def test_collects_in_order_with_receipt_stamps_and_qos(ros_probe, peer):
    topic = f'/{ros_probe.node.get_name()}/chatter'
    # Published before the probe subscribes: only a transient-local subscription gets them.
    publisher = peer.node.create_publisher(String, topic, LATCHED)
    for k in range(5):
        publisher.publish(String(data=f'early {k}'))
    before_ns = time.time_ns()
    latched = ros_probe.collect(String, topic, LATCHED, stamped=True)
    live = ros_probe.collect(String, topic)
    wait_until(lambda: len(latched) == 5, 'the five latched messages', TIMEOUT)
    wait_until(lambda: publisher.get_subscription_count() == 2, 'both subscriptions', TIMEOUT)
    assert ros_probe.matched_publishers(topic) == 2  # each subscription matched the publisher
    for k in range(3):
        publisher.publish(String(data=f'late {k}'))
    wait_until(lambda: len(live) == 3 and len(latched) == 8, 'the three live messages', TIMEOUT)

    assert [m.data for _, m in latched] == [f'early {k}' for k in range(5)] + [
        f'late {k}' for k in range(3)
    ]
    assert [m.data for m in live] == [f'late {k}' for k in range(3)]  # volatile: no history
    stamps = [t for t, _ in latched]
    assert stamps == sorted(stamps) and before_ns <= stamps[0] <= stamps[-1] <= time.time_ns()


def test_calls_a_service_and_times_out_on_a_missing_one(ros_probe, peer):
    name = f'/{ros_probe.node.get_name()}/toggle'
    peer.node.create_service(
        SetBool, name, lambda req, res: setattr(res, 'message', f'got {req.data}') or res
    )
    assert ros_probe.call(SetBool, name, SetBool.Request(data=True), TIMEOUT).message == 'got True'
    assert ros_probe.call(SetBool, name, SetBool.Request(data=False), TIMEOUT).message == (
        'got False'
    )
    started = time.monotonic()
    with pytest.raises(TimeoutError, match='service /nobody/home did not appear within 0.5 s'):
        ros_probe.call(SetBool, '/nobody/home', SetBool.Request(), 0.5)
    assert time.monotonic() - started >= 0.5


def test_wait_until_returns_the_value_or_names_what_it_waited_for():
    values = iter([0, None, '', 'third'])
    assert wait_until(lambda: next(values), 'a value', 1.0, poll=0.001) == 'third'
    started = time.monotonic()
    with pytest.raises(TimeoutError, match=r'timed out after 0.2 s waiting for the moon'):
        wait_until(lambda: False, 'the moon', 0.2)
    assert time.monotonic() - started >= 0.2


def test_close_stops_the_thread_and_shuts_the_context_down():
    probe = RosProbe('ros_probe_closing')
    thread = probe._thread
    assert probe.context.ok() and thread.is_alive()
    probe.close()
    assert not probe.context.ok() and not thread.is_alive()
    probe.close()  # a second close is harmless
